"""Nominal controllers for the safety-filter mode of a scenario (``nominal:``).

With a nominal controller, each agent's command is the safety filter's (:mod:`deadlock_cbf.safety_filter`): the
command closest to the nominal one u_ref that satisfies the barrier, bound and limit rows — the mode for a user's
own controller, planner or learned policy.  Without one (the default) the method's CLF is the nominal controller.

* ``{kind: proportional, gain: k, speed: s}``: u_ref = −k (x − g), its norm capped at s [length/s] (s optional);
* ``{kind: callable, function: "package.module:function"}``: ``function(t, x, goals) -> u_ref`` with t [s], x and
  goals (N, d), returning (N, d) — imported when the run starts.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ScenarioError

__all__ = ["Nominal", "nominal_from", "scaled_nominal", "KINDS"]

Array = NDArray[np.float64]
Nominal = Callable[[float, Array, Array], Array]
KINDS = ("clf", "proportional", "callable")


def _positive(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < np.inf:
        raise ScenarioError(f"{where}: nominal {key} must be a positive number. Got {key}={value!r}")
    return float(value)


def scaled_nominal(spec: Mapping[str, Any] | None, factor: float) -> Mapping[str, Any] | None:
    """A scenario's ``nominal:`` mapping for lengths × ``factor``: a proportional nominal's speed [length/s] scales
    (its gain is 1/s); a callable one is the user's and stays as it is."""
    if spec is None or spec.get("kind") != "proportional" or spec.get("speed") is None:
        return spec
    return {**spec, "speed": spec["speed"] * factor}


def nominal_from(spec: Mapping[str, Any] | None, where: str = "scenario") -> Nominal | None:
    """The nominal controller of a scenario's ``nominal:`` mapping (None: the method's CLF)."""
    if spec is None:
        return None
    if not isinstance(spec, Mapping):
        raise ScenarioError(f"{where}: nominal must be a mapping with a kind ({', '.join(KINDS)}). Got {spec!r}")
    kind = spec.get("kind")
    allowed = {"clf": {"kind"}, "proportional": {"kind", "gain", "speed"}, "callable": {"kind", "function"}}
    if kind not in allowed:
        raise ScenarioError(f"{where}: nominal kind must be one of {', '.join(KINDS)}. Got {kind!r}")
    unknown = sorted(set(spec) - allowed[kind])
    if unknown:
        raise ScenarioError(f"{where}: nominal {kind}: unknown key(s) {unknown}; allowed: {sorted(allowed[kind])}")
    if kind == "clf":
        return None
    if kind == "proportional":
        gain = _positive(where, "gain", spec.get("gain", 1.0))
        speed = _positive(where, "speed", spec["speed"]) if spec.get("speed") is not None else np.inf

        def proportional(t: float, x: Array, goals: Array) -> Array:
            u = -gain * (x - goals)
            norm = np.linalg.norm(u, axis=1, keepdims=True)
            return u * np.minimum(1.0, speed / np.maximum(norm, 1e-300))

        return proportional
    target = spec.get("function")
    if not isinstance(target, str) or target.count(":") != 1:
        raise ScenarioError(f"{where}: nominal callable needs function: \"package.module:function\". Got {target!r}")
    module, name = target.split(":")
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ScenarioError(f"{where}: nominal function {target!r} cannot be imported: {exc}") from None
    if not callable(fn):
        raise ScenarioError(f"{where}: nominal function {target!r} is not callable")

    def checked(t: float, x: Array, goals: Array) -> Array:
        try:
            u = np.asarray(fn(t, x.copy(), goals.copy()), dtype=float)
        except Exception as exc:  # noqa: BLE001 - the user's code: say whose error it is
            raise ScenarioError(f"nominal function {target!r} raised {type(exc).__name__}: {exc}") from exc
        if u.shape != x.shape or not np.all(np.isfinite(u)):
            raise ScenarioError(f"nominal function {target!r} must return finite u_ref of shape {x.shape}. "
                                f"Got shape {u.shape}")
        return u

    return checked
