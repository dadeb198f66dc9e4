"""The 60 reference cases of shared/vectors (an independent implementation of the paper preset)."""

from __future__ import annotations

import numpy as np
import pytest

from deadlock_cbf import Controller, Observation, Params, preset
from deadlock_cbf.rotation import rot2
from deadlock_cbf.sensing import observe


def _world(case):
    ags = case["agents"]
    x = np.array([a["x"] for a in ags])
    g = np.array([a["goal"] for a in ags])
    r = np.array([a["radius"] for a in ags])
    th = np.array([a["theta"] for a in ags])
    u = np.array([a["u_last"] for a in ags])
    return x, g, r, th, u


@pytest.mark.parametrize("solver", ["daqp", "quadprog", "clarabel"])
def test_vectors_batched(vectors, solver):
    for idx, case in enumerate(vectors["cases"]):
        ctl = Controller(case["method"], Params.from_mapping(case["params"], base=preset("paper")), solver=solver)
        x, g, r, th, u = _world(case)
        obs = observe(x, g, r, rot2(th), u)
        obs = observe(x, g, r, rot2(th), u, risk=ctl.risk(obs))
        cmd = ctl.command_batch(obs)[case["agent"]]
        _check(idx, case, cmd)


def test_vectors_single_agent_interface(vectors):
    """The per-agent (deployment) path gives the same commands from one robot's observation."""
    for idx, case in enumerate(vectors["cases"]):
        ctl = Controller(case["method"], Params.from_mapping(case["params"], base=preset("paper")))
        x, g, r, th, u = _world(case)
        risk = ctl.risk(observe(x, g, r, rot2(th), u))
        i = case["agent"]
        others = [j for j in range(len(x)) if j != i]
        obs = Observation(x=x[i], goal=g[i], radius=r[i], Q=th[i], u_last=u[i], neighbor_x=x[others],
                          neighbor_radius=r[others], neighbor_u=u[others], neighbor_risk=risk[others])
        _check(idx, case, ctl.command(obs))


def _check(idx, case, cmd):
    e = case["expected"]
    msg = f"case {idx} ({case['method']}, {case['params']['responsibility']})"
    np.testing.assert_allclose(cmd.u, e["u"], atol=1e-6, err_msg=msg)
    np.testing.assert_allclose(cmd.omega[0], e["omega"], atol=1e-6, err_msg=msg)
    np.testing.assert_allclose(cmd.zeta, e["zeta"], atol=1e-9, err_msg=msg)
    np.testing.assert_allclose(cmd.risk, e["risk"], rtol=1e-9, err_msg=msg)
    assert cmd.fallback == e["fallback"], msg
    assert int(cmd.aux_present.sum()) == e["aux_rows"], msg
    if e["delta"] is not None:
        np.testing.assert_allclose(cmd.delta, e["delta"], atol=1e-6, err_msg=msg)
