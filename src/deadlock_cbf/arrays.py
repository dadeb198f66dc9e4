"""Validated arrays: conversion and checks that raise one-line :class:`InvalidInputError` naming the bad value.

The compiled checks (finite, positive, a rotation) are what the one-robot fast path runs on every cycle
(:mod:`deadlock_cbf.observation`); NumPy's reductions cost microseconds on arrays this small.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from . import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators
from .errors import InvalidInputError

__all__ = ["as_array", "check_finite", "check_radius", "check_unit", "all_finite", "all_positive", "is_rotation",
           "is_empty", "MAX_MAGNITUDE"]

Array = NDArray[np.float64]


def as_array(name: str, value: ArrayLike, shape: tuple[int | None, ...]) -> Array:
    """``value`` as a float array of ``shape`` (None = any size), finite, or :class:`InvalidInputError`.

    The array is C-contiguous, aligned and writeable (copied where ``value`` is not): the compiled one-robot path
    (:meth:`deadlock_cbf.Controller.command`) calls its kernel's entry point directly and relies on it.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be numeric. Got: {value!r}") from None
    flags = arr.flags
    if not (flags.c_contiguous and flags.aligned and flags.writeable):
        arr = np.array(arr, order="C")
    got = arr.shape
    ok = len(got) == len(shape)
    if ok:
        for s, n in zip(shape, got):
            if s is not None and s != n:
                ok = False
    if not ok:
        want = "(" + ", ".join("·" if s is None else str(s) for s in shape) + ")"
        raise InvalidInputError(f"{name} must have shape {want}. Got shape {got}")
    check_finite(name, arr)
    return arr


#: coordinates, radii and velocities beyond this magnitude lose all precision in h = ‖x_i − x_j‖² − (r_i + r_j)²
MAX_MAGNITUDE = 1e12


@njit(cache=True)
def all_finite(flat: Array) -> bool:
    for v in flat:
        if not abs(v) <= MAX_MAGNITUDE:  # also false for NaN
            return False
    return True


@njit(cache=True)
def all_positive(flat: Array) -> bool:
    for v in flat:
        if not v > 0.0:
            return False
    return True


def check_finite(name: str, arr: Array) -> None:
    """Raise :class:`InvalidInputError` naming the first non-finite (or absurdly large) entry of ``arr``."""
    if all_finite(arr.reshape(-1)):  # the common case, compiled: NumPy's reductions cost µs on tiny arrays
        return
    idx = tuple(int(i) for i in np.argwhere(~(np.abs(arr) <= MAX_MAGNITUDE))[0])
    bad = float(arr[idx])
    if np.isfinite(bad):
        raise InvalidInputError(f"{name}[{idx}] = {bad!r} is beyond ±{MAX_MAGNITUDE:g}, where the barrier loses "
                                f"all precision; rescale the scenario's lengths")
    raise InvalidInputError(f"{name} must be finite. Got {name}[{idx}] = {bad!r}")


def is_empty(value: object) -> bool:
    """None, or an empty list/array: no neighbours (or obstacles)."""
    return value is None or (isinstance(value, (list, tuple, np.ndarray)) and len(value) == 0)


@njit(cache=True)
def is_rotation(Q: Array) -> bool:
    """QᵀQ = I and det Q = +1 to 1e-6."""
    d = Q.shape[0]
    for a in range(d):
        for b in range(d):
            s = 0.0
            for c in range(d):
                s += Q[c, a] * Q[c, b]
            if abs(s - (1.0 if a == b else 0.0)) > 1e-6:
                return False
    return np.linalg.det(Q) > 0.0


def check_radius(name: str, r: Array) -> None:
    if all_positive(r.reshape(-1)):
        return
    idx = tuple(int(i) for i in np.argwhere(~(r > 0))[0])
    raise InvalidInputError(f"{name} must be > 0. Got {name}[{idx}] = {float(r[idx])!r}")


def check_unit(name: str, v: Array) -> Array:
    """``v`` if every value lies in [0, 1]; else a one-line error naming the first that does not."""
    bad = ~((v >= 0.0) & (v <= 1.0))
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InvalidInputError(f"{name} must lie in [0, 1] (a broadcast waiting). Got {name}[{idx}] = "
                                f"{float(v[idx])!r}")
    return v
