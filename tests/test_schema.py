"""The JSON Schema of the scenario format (docs/schema/scenario.schema.json, for editors): every built-in, every
example and the documented full file validate; the schema's keys are exactly the loader's; what it rejects, the
loader rejects too."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
import yaml

jsonschema = pytest.importorskip("jsonschema")

from deadlock_cbf import ScenarioError, builtin  # noqa: E402
from deadlock_cbf.builtins import BUILTINS  # noqa: E402
from deadlock_cbf.scenario_file import _AGENT_KEYS, _OBSTACLE_KEYS, _TOP_KEYS, from_mapping  # noqa: E402

ROOT = Path(__file__).parents[1]
SCHEMA = json.loads((ROOT / "docs" / "schema" / "scenario.schema.json").read_text())
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def test_schema_is_valid_and_has_the_loaders_keys():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    props = SCHEMA["properties"]
    assert set(props) == _TOP_KEYS
    assert set(props["agents"]["items"]["properties"]) == _AGENT_KEYS
    assert set(props["obstacles"]["items"]["properties"]) == _OBSTACLE_KEYS


@pytest.mark.parametrize("name", sorted(BUILTINS))
def test_builtins_validate(name):
    VALIDATOR.validate(json.loads(json.dumps(builtin(name).to_mapping())))


@pytest.mark.parametrize("path", sorted(p for p in (ROOT / "examples").glob("*.yaml") if p.name != "sweep.yaml"),
                         ids=lambda p: p.stem)
def test_examples_validate(path):
    VALIDATOR.validate(yaml.safe_load(path.read_text()))


def test_documented_full_file_validates():
    import deadlock_cbf.scenarios as module

    VALIDATOR.validate(yaml.safe_load(textwrap.dedent(module.__doc__.split("::")[1].split("\n\n")[1])))


@pytest.mark.parametrize("doc", [
    {"agents": [{"start": [0, 0], "goal": [1, 0], "radius": 1, "colour": "red"}]},
    {"agents": [{"start": [0, 0], "goal": [1, 0], "radius": -1}]},
    {"agents": [{"start": [0, 0], "goal": [1, 0]}]},
    {"agents": [{"start": [0, 0], "goal": [1, 0], "radius": 1}], "dynamics": "bicycle"},
    {"agents": [{"start": [0, 0], "goal": [1, 0], "radius": 1}], "obstacles": [{"center": [0, 3]}]},
    {"agents": []},
])
def test_what_the_schema_rejects_the_loader_rejects(doc):
    assert not VALIDATOR.is_valid(doc)
    with pytest.raises(ScenarioError):
        from_mapping(doc)


SWEEP_SCHEMA = json.loads((ROOT / "docs" / "schema" / "sweep.schema.json").read_text())


def _builtin_enums(node: object) -> list[list[str]]:
    """Every ``builtin`` enum of a schema, wherever it is written."""
    if isinstance(node, dict):
        found = [node["builtin"]["enum"]] if isinstance(node.get("builtin"), dict) and "enum" in node["builtin"] else []
        return found + [e for v in node.values() for e in _builtin_enums(v)]
    return [e for v in node for e in _builtin_enums(v)] if isinstance(node, list) else []


def test_sweep_schema_has_the_parsers_keys_and_validates_the_shipped_sweeps():
    from deadlock_cbf.sweep.spec import _BLOCK, _SCENARIO, _TOP

    jsonschema.Draft202012Validator.check_schema(SWEEP_SCHEMA)
    assert set(SWEEP_SCHEMA["properties"]) == _TOP | _BLOCK
    assert set(SWEEP_SCHEMA["$defs"]["block"]["properties"]) == _BLOCK
    assert set(SWEEP_SCHEMA["$defs"]["scenario"]["properties"]) == _SCENARIO
    assert SWEEP_SCHEMA["$defs"]["scenario"]["properties"]["builtin"]["enum"] == sorted(BUILTINS)
    assert all(e == sorted(BUILTINS) for e in _builtin_enums(SWEEP_SCHEMA))  # every copy of the list, not one
    validator = jsonschema.Draft202012Validator(SWEEP_SCHEMA)
    for path in (ROOT / "examples" / "sweep.yaml", ROOT / "benchmarks" / "evidence.yaml",
                 ROOT / "benchmarks" / "unseen.yaml", ROOT / "benchmarks" / "campaign.yaml",
                 ROOT / "benchmarks" / "screen.yaml", ROOT / "benchmarks" / "holdout.yaml",
                 ROOT / "benchmarks" / "generalization.yaml", ROOT / "benchmarks" / "layouts.yaml",
                 ROOT / "docs" / "results" / "reproduce" / "fig4.sweep.yaml"):
        validator.validate(yaml.safe_load(path.read_text()))


@pytest.mark.parametrize("bad", [
    {"runs": [{"scenarios": ["head-on"], "trials": 2, "seeds": [1]}]},
    {"runs": [{"scenarios": [{"builtin": "nope"}]}]},
    {"runs": [{"scenarios": ["head-on"], "methods": ["fast"]}]},
    {"scenarios": ["head-on"], "runs": [{"scenarios": ["head-on"]}]},
    {"runs": [{"scenarios": [{"builtin": "head-on", "file": "x.yaml"}]}]},
])
def test_what_the_sweep_schema_rejects_the_parser_rejects(bad):
    from deadlock_cbf.sweep import SweepError, parse_sweep

    assert not jsonschema.Draft202012Validator(SWEEP_SCHEMA).is_valid(bad)
    with pytest.raises(SweepError):
        parse_sweep(bad)
