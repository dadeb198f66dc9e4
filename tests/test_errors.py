"""Bad input gets a clear error of the library's own type, naming the bad value."""

from __future__ import annotations

import numpy as np
import pytest

from deadlock_cbf import (
    Controller,
    InvalidInputError,
    InvalidParameterError,
    Observation,
    Params,
    ScenarioError,
    SolverNotFoundError,
    preset,
)
from deadlock_cbf.builtins import builtin
from deadlock_cbf.scenario_file import from_mapping
from deadlock_cbf.scenarios import Scenario
from deadlock_cbf.sensing import observe


def _obs(**kw):
    base = dict(x=[0.0, 0.0], goal=[5.0, 0.0], radius=1.0, Q=0.0, neighbor_x=[[3.0, 0.0]], neighbor_radius=[1.0])
    base.update(kw)
    return Observation(**base)


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"x": [np.nan, 0.0]}, ["x", "finite", "nan"]),
        ({"goal": [np.inf, 0.0]}, ["goal", "finite", "inf"]),
        ({"x": [0.0, 0.0, 0.0]}, ["goal", "shape"]),
        ({"radius": 0.0}, ["radius", "> 0", "0.0"]),
        ({"radius": -1.0}, ["radius", "-1.0"]),
        ({"neighbor_radius": [-2.0]}, ["neighbor_radius", "-2.0"]),
        ({"neighbor_x": [[1.0, 2.0, 3.0]]}, ["neighbor_x", "shape"]),
        ({"Q": np.ones((3, 3))}, ["Q", "shape"]),
        ({"u_last": ["a", "b"]}, ["u_last", "numeric"]),
        ({"x": [0.0, 0.0, 0.0, 0.0], "goal": [1.0] * 4}, ["x", "2 or 3 coordinates"]),  # 4-D: refused early
    ],
)
def test_bad_observation(kw, words):
    with pytest.raises(InvalidInputError) as err:
        _obs(**kw)
    for w in words:
        assert w in str(err.value)


def test_bad_batch_shapes():
    obs = observe(np.zeros((2, 2)) + [[0, 0], [9, 0]], np.ones((2, 2)), np.ones(2), np.stack([np.eye(2)] * 2),
                  np.zeros((2, 2)))
    obs.goal = np.ones((3, 2))
    with pytest.raises(InvalidInputError, match="goal must have shape"):
        Controller("adaptive").command_batch(obs)


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"gamma": 0.0}, ["gamma", "> 0"]),
        ({"q": -1.0}, ["q", "-1.0"]),
        ({"epsilon": -0.1}, ["epsilon", ">= 0"]),
        ({"psi_min": 1.5}, ["psi_min", "[0, 1)"]),
        ({"alpha": float("nan")}, ["alpha", "finite"]),
        ({"beta": "fast"}, ["beta", "real number", "fast"]),
        ({"responsibility": "blame"}, ["responsibility", "blame"]),
        ({"sensing_radius": 0.0}, ["sensing_radius", "> 0"]),
        ({"u_max": -3.0}, ["u_max", "-3.0"]),
        ({"rotation_center": [1.0]}, ["rotation_center"]),
    ],
)
def test_bad_parameters(kw, words):
    with pytest.raises(InvalidParameterError) as err:
        Params(**kw)
    for w in words:
        assert w in str(err.value)


def test_unknown_parameter_name():
    with pytest.raises(InvalidParameterError, match=r"unknown parameter name\(s\) \['gama'\]"):
        Params.from_mapping({"gama": 1.0})
    with pytest.raises(InvalidParameterError, match="gama"):
        preset("paper").replace(gama=2.0)
    with pytest.raises(InvalidParameterError, match="unknown preset"):
        preset("fast")


def test_unknown_method_and_solver():
    with pytest.raises(InvalidParameterError, match="unknown method 'cbf'"):
        Controller("cbf")
    with pytest.raises(SolverNotFoundError, match="unknown QP solver 'gurobi'"):
        Controller("adaptive", solver="gurobi")


def test_rotation_center_dimension():
    obs = observe(np.array([[0.0, 0.0, 0.0]]), np.ones((1, 3)), np.ones(1), np.eye(3)[None], np.zeros((1, 3)))
    with pytest.raises(InvalidParameterError, match="rotation_center has 2 coordinates"):
        Controller("adaptive", preset("paper").replace(rotation_center=(0.0, 0.0))).command_batch(obs)


def test_risk_responsibility_needs_broadcast_risk():
    with pytest.raises(InvalidInputError, match="broadcast risk"):
        Controller("adaptive", Params(responsibility="risk")).command(_obs())


def test_overlap_at_start():
    with pytest.raises(ScenarioError, match=r"agents 0 and 1 overlap at the start \(h < 0\)"):
        Scenario(name="x", starts=np.array([[0.0, 0.0], [1.0, 0.0]]), goals=np.zeros((2, 2)),
                 radii=np.array([1.0, 1.0]))
    with pytest.raises(ScenarioError, match="overlaps obstacle 0"):
        Scenario(name="x", starts=np.array([[0.0, 0.0]]), goals=np.zeros((1, 2)), radii=np.array([1.0]),
                 obstacles_x=np.array([[0.5, 0.0]]), obstacles_r=np.array([1.0]))


@pytest.mark.parametrize(
    "data, words",
    [
        ({"agents": [{"start": [0, 0], "goal": [1, 1], "radius": 1}], "speed": 3}, ["unknown key", "speed"]),
        ({"agents": [{"start": [0, 0], "goal": [1, 1], "radius": 1, "colour": "red"}]}, ["agents[0]", "colour"]),
        ({"agents": [{"start": [0, 0], "goal": [1, 1]}]}, ["missing key", "radius"]),
        ({"agents": [{"start": [0, 0], "goal": [1, 1, 2], "radius": 1}]}, ["goal", "2 numbers"]),
        ({"agents": [{"start": [0, 0], "goal": [1, 1], "radius": -1}]}, ["radius", "-1"]),
        ({"agents": [{"start": [0, 0], "goal": [1, 1], "radius": 1}], "dt": 0}, ["dt", "> 0"]),
        ({"agents": [{"start": [0, 0], "goal": [1, 1], "radius": 1}], "steps": 2.5}, ["steps", "2.5"]),
        ({"agents": [{"start": [0, 0], "goal": [1, 1], "radius": 1}], "dynamics": "car"}, ["dynamics", "car"]),
        ({"agents": [{"start": [0, 0], "goal": [1, 1], "radius": 1}], "params": {"gama": 1}}, ["gama"]),
        ({"agents": [{"start": [0, 0], "goal": [1, 1], "radius": 1}], "obstacles": [{"center": [0, 5]}]},
         ["obstacles[0]", "radius"]),
        ({"agents": []}, ["agents"]),
        ({"agents": [{"start": [0, 0, 0, 0], "goal": [1, 1, 1, 1], "radius": 1}]}, ["d = 2 or 3"]),
        ({"agents": [{"start": [0, 0, 0], "goal": [1, 1, 1], "radius": 1}], "dynamics": "unicycle"}, ["unicycle"]),
    ],
)
def test_bad_scenarios(data, words):
    with pytest.raises(ScenarioError) as err:
        from_mapping(data, source="bad.yaml")
    for w in words:
        assert w in str(err.value)


def test_builtin_errors():
    with pytest.raises(ScenarioError, match="unknown scenario"):
        builtin("nope")
    with pytest.raises(ScenarioError, match="fixed number of agents"):
        builtin("paper-swap", 5)


@pytest.mark.parametrize("value", [True, "1.5", [1.0], None])
def test_parameter_values_must_be_numbers(value):
    with pytest.raises(InvalidParameterError, match="gamma must be a real number"):
        Params(gamma=value)


def test_yaml_files_strict(tmp_path):
    from deadlock_cbf.scenario_file import load_scenario

    agent = "agents:\n  - {start: [0, 0], goal: [5, 0], radius: 1}\n"
    dup = tmp_path / "dup.yaml"
    dup.write_text(agent + "dt: 0.05\ndt: 0.1\n")
    with pytest.raises(ScenarioError, match="'dt' is given twice"):
        load_scenario(dup)
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(agent.encode() + b"description: caf\xe9\n")
    with pytest.raises(ScenarioError, match="not UTF-8"):
        load_scenario(latin)
    with pytest.raises(ScenarioError, match="is a folder"):
        load_scenario(tmp_path)


@pytest.mark.parametrize("argv, words", [
    (["run", "head-on", "--method", "adaptive", "--seed", "-1"], ["seed", "non-negative"]),
    (["run", "head-on", "--method", "adaptive", "--steps", "1000000000"], ["GiB record"]),
    (["run", "circle-swap", "--agents", "200000", "--method", "adaptive"], ["200000 agents", "100000"]),
    (["run", "circle-swap", "--agents", "3000", "--method", "adaptive", "--steps", "2"], ["sensing radius"]),
    (["run", "crossing", "--agents", "3", "--method", "adaptive"], ["even number"]),
    (["reproduce", "--jobs", "0"], ["--jobs", "positive"]),
])
def test_cli_sizes_and_counts_are_checked(tmp_path, capsys, argv, words):
    from deadlock_cbf.cli import main

    out = ["--out", str(tmp_path / "o")]
    assert main(argv + out) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "o").exists() and not any(p.name.startswith(".") for p in tmp_path.iterdir())


def test_impossible_tasks_warn_and_bad_tasks_fail():
    from deadlock_cbf import ImpossibleTaskWarning

    starts, r = np.array([[0.0, 0.0], [8.0, 0.0]]), np.array([1.0, 1.0])
    with pytest.warns(ImpossibleTaskWarning, match="agents 0 and 1 overlap at the goal"):
        Scenario(name="x", starts=starts, goals=np.array([[4.0, 0.0], [4.5, 0.0]]), radii=r)
    with pytest.warns(ImpossibleTaskWarning, match="overlaps obstacle 0 at the goal"):
        Scenario(name="x", starts=starts, goals=np.array([[4.0, 0.0], [-4.0, 0.0]]), radii=r,
                 obstacles_x=np.array([[4.0, 3.0]]), obstacles_r=np.array([2.5]))
    with pytest.raises(ScenarioError, match="goal_tolerance must be finite"):
        Scenario(name="x", starts=starts, goals=-starts, radii=r, goal_tolerance=float("inf"))
    with pytest.raises(ScenarioError, match="headings only apply to unicycle"):
        Scenario(name="x", starts=starts, goals=-starts, radii=r, headings=np.zeros(2))


def test_python_api_garbage_is_refused():
    from deadlock_cbf import simulate

    with pytest.raises(ScenarioError, match="one radius per obstacle"):
        Scenario(name="x", starts=[[0.0, 0.0]], goals=[[5.0, 0.0]], radii=[1.0], obstacles_x=[[9.0, 9.0]])
    with pytest.raises(ScenarioError, match="one radius per obstacle"):
        Scenario(name="x", starts=[[0.0, 0.0]], goals=[[5.0, 0.0]], radii=[1.0], obstacles_x=[[9.0, 9.0], [-9, 9]],
                 obstacles_r=[1.0])
    sc = Scenario(name="lists", starts=[[0.0, 0.0], [9.0, 0.0]], goals=[[9.0, 0.0], [0.0, 0.0]], radii=[1.0, 1.0])
    assert sc.starts.dtype == float and sc.obstacles_x.shape == (0, 2)
    for steps in (-5, 2.5, 0, True):
        with pytest.raises(ScenarioError, match="steps must be a positive integer"):
            simulate(sc, Controller("adaptive"), steps=steps)
    with pytest.raises(ScenarioError, match="seed must be a non-negative integer"):
        sc.perturbed(-1)
    with pytest.raises(InvalidInputError, match="Q must be a rotation"):
        _obs(Q=[[1.0, 0.0], [0.0, 2.0]])
    with pytest.raises(InvalidInputError, match="Q must be a rotation"):
        _obs(Q=[[1.0, 0.0], [0.0, -1.0]])  # a reflection
    assert _obs(neighbor_x=[], neighbor_radius=[]).neighbor_x.shape == (0, 2)
    with pytest.raises(InvalidParameterError, match="unknown preset"):
        preset([])  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="beyond"):
        Params(gamma=1e300)
    with pytest.raises(InvalidInputError, match="beyond"):
        _obs(x=[1e300, 0.0])
    ctl = Controller("adaptive")
    with pytest.raises(InvalidParameterError, match="params must be a deadlock_cbf.Params"):
        ctl.params = {"gamma": 2.0}  # type: ignore[assignment]


@pytest.mark.parametrize("text, words", [
    ("agents:\n  - {start: [0, 0], goal: [1, 0]\n  - x: 1\n", "at line 3, column 3"),
    ("a: b: c\n", "mapping values are not allowed in this context at line 1, column 5"),
])
def test_yaml_syntax_errors_are_one_line(tmp_path, capsys, text, words):
    from deadlock_cbf.cli import main

    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["run", str(path), "--method", "adaptive", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and words in err and "not valid YAML" in err


def _plain_fields(rng, d=2, k=5):
    from deadlock_cbf.rotation import rot2

    Q = rot2(np.array([0.4]))[0] if d == 2 else np.eye(3)
    return {"x": rng.normal(size=d), "goal": rng.normal(size=d) * 5, "radius": 0.7, "Q": np.ascontiguousarray(Q),
            "u_last": rng.normal(size=d), "neighbor_x": rng.normal(size=(k, d)) * 4,
            "neighbor_radius": rng.uniform(0.3, 1.0, k), "neighbor_u": rng.normal(size=(k, d)),
            "neighbor_waiting": rng.uniform(0.0, 1.0, k), "neighbor_risk": rng.normal(size=k)}


@pytest.mark.parametrize("d", [2, 3])
def test_the_observation_fast_path_equals_the_checked_path(d):
    """Plain float arrays take the one-pass fast path; lists take the field-by-field path: the same observation,
    the same command."""
    from deadlock_cbf import Controller, Observation

    rng = np.random.default_rng(3)
    fields = _plain_fields(rng, d)
    fast = Observation(**fields)
    slow = Observation(**{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in fields.items()})
    for name in fast.__dataclass_fields__:
        a, b = getattr(fast, name), getattr(slow, name)
        if a is None or b is None:
            assert a is b, name
        else:
            np.testing.assert_array_equal(a, b, err_msg=name)
            assert np.asarray(a).dtype == np.asarray(b).dtype and np.shape(a) == np.shape(b), name
    ctl = Controller("adaptive")
    ca, cb = ctl.command(fast), ctl.command(slow)
    np.testing.assert_array_equal(ca.u, cb.u)
    assert ca.zeta == cb.zeta and ca.risk == cb.risk


@pytest.mark.parametrize("field, index, value, message", [
    ("neighbor_x", (2, 1), np.nan, r"neighbor_x must be finite. Got neighbor_x\[\(2, 1\)\] = nan"),
    ("u_last", (0,), np.inf, r"u_last must be finite"),
    ("neighbor_radius", (3,), -0.5, r"neighbor_radius must be > 0. Got neighbor_radius\[\(3,\)\] = "),
    ("x", (1,), 2e12, r"x\[\(1,\)\] = 2000000000000.0 is beyond"),
    ("Q", (0, 0), 0.9, r"Q must be a rotation"),
    ("neighbor_waiting", (1,), 1.5, r"neighbor_waiting must lie in \[0, 1\] \(a broadcast waiting\). Got "
                                    r"neighbor_waiting\[\(1,\)\] = 1.5"),
    ("neighbor_risk", (2,), np.inf, r"neighbor_risk must be finite. Got neighbor_risk\[\(2,\)\] = inf"),
    ("neighbor_waiting", (4,), np.nan, r"neighbor_waiting must be finite. Got neighbor_waiting\[\(4,\)\] = nan"),
])
def test_bad_values_in_plain_arrays_are_named_as_before(field, index, value, message):
    """The fast path only accepts; a bad value in a plain array goes to the checked path, which names it."""
    from deadlock_cbf import Observation

    fields = _plain_fields(np.random.default_rng(5))
    fields[field] = fields[field].copy()
    fields[field][index] = value
    with pytest.raises(InvalidInputError, match=message):
        Observation(**fields)
    fields["radius"] = -1.0
    fields[field][index] = 0.5 if field != "Q" else 1.0
    with pytest.raises(InvalidInputError, match="radius must be > 0"):
        Observation(**fields)


def test_waiting_names_a_misshaped_input():
    from deadlock_cbf import Controller, InvalidInputError
    from deadlock_cbf.sensing import observe

    ctl = Controller()
    x, r = np.zeros((3, 2)), np.ones(3)
    with pytest.raises(InvalidInputError, match="takes an ObservationBatch"):
        ctl.waiting(x)  # type: ignore[arg-type]
    obs = observe(x + np.arange(3)[:, None] * 3.0, x + 5.0, r, np.stack([np.eye(2)] * 3), np.zeros((3, 2)))
    obs.u_last = np.full((3, 2), np.nan)
    with pytest.raises(InvalidInputError, match="u_last"):
        ctl.waiting(obs)
    obs.u_last = np.zeros((3, 2))
    assert ctl.waiting(obs).shape == (3,)
