"""docs/extending.md's worked example runs: a new barrier shape is one new module plus a registration line."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from deadlock_cbf import Controller, InvalidParameterError, Params, builtin, compute_metrics, simulate
from deadlock_cbf.sensing import observe

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "examples"))
import linear_barrier  # noqa: E402


def test_example_barrier_gradient():
    rng = np.random.default_rng(3)
    xi, xj = rng.normal(size=2), rng.normal(size=2) + 3
    grad = np.empty(2)
    h = linear_barrier.linear_barrier(xi, xj, 1.5, grad)
    assert h == pytest.approx(np.linalg.norm(xi - xj) - 1.5)
    fd = [(linear_barrier.linear_barrier(xi + 1e-6 * e, xj, 1.5, np.empty(2))
           - linear_barrier.linear_barrier(xi - 1e-6 * e, xj, 1.5, np.empty(2))) / 2e-6 for e in np.eye(2)]
    np.testing.assert_allclose(grad, fd, atol=1e-8)


def test_example_formulation_uses_its_barrier_and_reaches_the_goals():
    p = Params(formulation="roundabout-linear")
    rng = np.random.default_rng(1)
    x = np.array([[0.0, 0.0], [5.0, 0.5]])
    obs = observe(x, x[::-1], np.full(2, 2.0), np.broadcast_to(np.eye(2), (2, 2, 2)).copy(), rng.normal(size=(2, 2)))
    qp = Controller("adaptive", p).build(obs)
    lay = qp.layout
    d = x[0] - x[1]
    np.testing.assert_allclose(qp.A[0, lay.cbf.start, :2], -d / np.linalg.norm(d))  # −∇h of the new barrier
    assert qp.b[0, lay.cbf.start] == pytest.approx(0.5 * p.alpha * (np.linalg.norm(d) - 4.0))
    traj = simulate(builtin("circle-swap", 6), Controller("adaptive", p), steps=1500, stop_when_settled=True)
    m = compute_metrics(traj)
    assert m["all_reached"] and m["collisions"] == 0


def test_unregistered_kernel_is_a_clear_error():
    import dataclasses
    from typing import NamedTuple

    from deadlock_cbf.formulations import FORMULATIONS, roundabout

    class Orphan(NamedTuple):
        method: int

    FORMULATIONS["orphan"] = dataclasses.replace(roundabout.FORMULATION, name="orphan",
                                                 gains=lambda p, m, d: Orphan(0))
    try:
        ctl = Controller("adaptive", Params(formulation="orphan"))
        with pytest.raises(InvalidParameterError, match="no compiled kernel registered"):
            ctl.command_batch(observe(np.zeros((1, 2)), np.ones((1, 2)), np.ones(1), np.eye(2)[None],
                                      np.zeros((1, 2))))
    finally:
        del FORMULATIONS["orphan"]


def test_cache_stamp_follows_registered_sources(tmp_path):
    from deadlock_cbf import _numba_cache

    before = _numba_cache.package_stamp()
    src = tmp_path / "mine.py"
    src.write_text("x = 1\n")
    _numba_cache.EXTRA_SOURCES.add(str(src))
    try:
        with_file = _numba_cache.package_stamp()
        src.write_text("x = 2\n")
        assert len({before, with_file, _numba_cache.package_stamp()}) == 3
    finally:
        _numba_cache.EXTRA_SOURCES.discard(str(src))
