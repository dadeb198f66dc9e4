"""Detours (deadlock_cbf.detour): an agent held for long re-plans its route round the agents at rest beside it.

The hold: a one-lane corridor through a wall, an agent parked at its goal in the corridor's middle, and a traveller
whose shortest route leads through it; a second door farther along the wall.  The local rules cannot resolve it
(the parked agent makes room along the lane, not out of it); with a detour the traveller takes the other door.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import drive_agents, observed, random_params
from deadlock_cbf import Controller, InvalidParameterError, Params, Scenario, compute_metrics, preset, simulate
from deadlock_cbf.detour import LEFT, LOCAL, WAITING, at_rest, left, plan, tick
from deadlock_cbf.detour import step as detour_step
from deadlock_cbf.simulator import initial_state, step


def _line(a, b, r):
    n = int(np.ceil(np.linalg.norm(np.subtract(b, a)) / r)) + 1
    return np.linspace(a, b, n), np.full(n, r)


def corridor_hold(scale: float = 1.0, door: float = 9.0) -> Scenario:
    """A wall along x = 0 with a one-lane corridor (x ∈ [−3, 3], free width 2.2 for radius 1) at y = 0 and a door
    at y = ``door``; agent 1 parked at its goal (0, 0) in the corridor, agent 0 from (−7, 0) to (7, 0)."""
    parts = [_line([-3, 1.6], [3, 1.6], 0.5), _line([-3, -1.6], [3, -1.6], 0.5),
             _line([0, 1.6], [0, door - 1.7], 0.5), _line([0, door + 1.7], [0, 16], 0.5),
             _line([0, -1.6], [0, -16], 0.5)]
    ox, orad = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    starts, goals = np.array([[-7.0, 0.0], [0.0, 0.0]]), np.array([[7.0, 0.0], [0.0, 0.0]])
    return Scenario(name="corridor hold", starts=scale * starts, goals=scale * goals, radii=np.full(2, scale),
                    obstacles_x=scale * ox, obstacles_r=scale * orad, steps=2400)


def _params(seed: int, scale: float = 1.0, **fixed) -> Params:
    """Random all-distinct parameters; the margin (a length) below a tenth of the corridor's spare width."""
    rng = np.random.default_rng(seed)
    return random_params(rng, "roundabout", **{"stall_speed": rng.uniform(0.15, 0.25),
                                                "margin": rng.uniform(0.01, 0.08) * scale, **fixed})


def _first_detour(sc: Scenario, ctl: Controller, steps: int) -> float | None:
    """The time [s] of the first step that ends with a detour, or None."""
    state = initial_state(sc, ctl)
    for _ in range(steps):
        state, _ = step(sc, state, ctl)
        if state.detours:
            return state.t
    return None


@pytest.mark.parametrize("method", ["adaptive", "deadlock-resolution"])
@pytest.mark.parametrize("scale, seed", [(0.5, 1), (1.0, 2), (3.0, 3)])
def test_a_held_agent_takes_the_other_door(method, scale, seed):
    sc = corridor_hold(scale)
    p = _params(seed, scale)
    held = compute_metrics(simulate(sc, Controller(method, p.replace(detour_after=0.0))))
    assert not held["reached"][0], "the hold is a real one: without detours the traveller stays"
    traj = simulate(sc, Controller(method, p))
    m = compute_metrics(traj)
    assert m["all_reached"] and m["collisions"] == 0 and m["fallbacks"] == 0
    door = 9.0 * scale
    assert np.max(traj.x[:, 0, 1]) > door - 1.5 * scale, "the traveller went round by the door"


def test_the_clock_is_wired_to_detour_after_and_gamma():
    """The held traveller's clock restarts (it plans) when it reaches τ_d/γ, for two values of τ_d."""
    sc = corridor_hold()
    p = _params(4)
    for tau in (6.0 + 2.0 * p.gamma, 13.0 + 3.0 * p.gamma):
        ctl = Controller("adaptive", p.replace(detour_after=tau))
        state, clocks = initial_state(sc, ctl), [0.0]
        for _ in range(int((60.0 + 4 * tau / p.gamma) / sc.dt)):
            state, _ = step(sc, state, ctl)
            clocks.append(float(state.detour_clock[0]))
            if clocks[-1] == 0.0 and clocks[-2] > 0.5 * tau / p.gamma:
                break
        else:
            pytest.fail("the held traveller never planned")
        assert tau / p.gamma - 1.01 * sc.dt <= clocks[-2] < tau / p.gamma
        assert max(clocks[:-1]) < tau / p.gamma


def test_agents_reproduce_simulate_through_a_detour():
    sc = corridor_hold()
    ctl = Controller("adaptive", _params(5))
    first = _first_detour(sc, ctl, 3000)
    assert first is not None
    steps = int(first / sc.dt) + 200
    traj = simulate(sc, ctl, steps=steps)
    agents, x = drive_agents(sc, ctl, steps, 1e-12, traj)
    np.testing.assert_allclose(x, traj.x[-1], atol=1e-12)


def test_who_goes_on_the_map():
    """Agents at rest (speed below ν γ r_j) within LOCAL radii, surface to surface; not movers, not far ones, not
    obstacles — restated here from the docstring."""
    rng = np.random.default_rng(6)
    p = _params(6)
    r = rng.uniform(0.5, 1.5, 5)
    x = np.array([[0.0, 0.0], [r[0] + r[1] + 0.1, 0.0], [0.0, r[0] + r[2] + 0.5 * LOCAL * r[0]],
                  [-(r[0] + r[3] + 1.01 * LOCAL * r[0]), 0.0], [0.0, -(r[0] + r[4] + 0.2)]])
    slow = 0.9 * p.stall_speed * p.gamma
    u = np.array([[0.0, 0.0], [slow * r[1], 0.0], [0.0, -slow * r[2]], [0.0, 0.0], [1.1 * p.stall_speed * p.gamma
                                                                                  * r[4], 0.0]])
    obs = observed(x, x, r, u, obstacle_x=np.array([[2.0, 2.0]]), obstacle_radius=np.array([0.4]))
    rest = at_rest(obs, 0, p.gamma, p.stall_speed)
    others = {tuple(np.round(obs.other_x[0, k], 9)) for k in np.flatnonzero(rest)}
    assert others == {tuple(np.round(x[1], 9)), tuple(np.round(x[2], 9))}


def test_no_plan_without_agents_at_rest_or_with_the_goal_sealed():
    p = _params(7)
    x = np.array([[0.0, 0.0], [3.0, 0.0]])
    moving = observed(x, x + 5.0, np.ones(2), np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert plan(moving, 0, np.array([6.0, 0.0]), np.zeros((0, 2)), np.zeros(0), p.gamma, p.stall_speed) is None
    ring = np.array([[6.0 + 2.0 * np.cos(a), 2.0 * np.sin(a)] for a in np.linspace(0, 2 * np.pi, 9)[:-1]])
    xs = np.concatenate([[[1.0, 0.0]], ring])
    sealed = observed(xs, xs, np.ones(len(xs)), np.zeros_like(xs))  # a ring of agents at rest round (6, 0)
    assert plan(sealed, 0, np.array([6.0, 0.0]), np.zeros((0, 2)), np.zeros(0), p.gamma, p.stall_speed) is None
    open_ = plan(sealed, 0, np.array([0.0, 6.0]), np.zeros((0, 2)), np.zeros(0), p.gamma, p.stall_speed)
    assert open_ is not None and open_.reaches(xs[0])


@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=200), st.floats(0.01, 0.2), st.floats(0.1, 5.0))
def test_the_clock_runs_up_while_waiting_and_down_while_not(waits, dt, after):
    clock, due_at = np.zeros(1), []
    net = 0.0
    for k, w in enumerate(waits):
        clock, due = tick(clock, np.array([w]), dt, after)
        net = max(net + (dt if w > WAITING else -dt), 0.0)
        if net >= after:
            due_at.append(k)
            net = 0.0
        assert clock[0] >= 0.0 and abs(clock[0] - net) < 1e-9
        assert bool(due[0]) == (due_at[-1:] == [k])


def test_detours_only_where_they_belong_and_bad_values():
    p = _params(8)
    assert Controller("adaptive", p).detour_after == pytest.approx(p.detour_after / p.gamma)
    assert Controller("deadlock-resolution", p).detour_after > 0
    assert Controller("clf-cbf", p).detour_after == 0.0  # plain clf-cbf stays plain
    assert Controller("adaptive", p.replace(route="none")).detour_after == 0.0
    assert Controller("adaptive", preset("paper")).detour_after == 0.0
    with pytest.raises(InvalidParameterError, match="detour_after must be >= 0"):
        p.replace(detour_after=-1.0)
    with pytest.raises(InvalidParameterError, match="detour_after"):
        preset("paper").replace(detour_after=5.0)


@pytest.mark.parametrize("scale", [0.5, 1.0, 3.0])
def test_a_plan_reaches_an_agent_in_the_mouth_of_the_gap_it_closes(scale):
    """The traveller pressed on the parked agent stands within the clearance of the fillers that close the lane on
    its plan's map, where no cell is reached; the plan reaches it within REACH radii (routing's way out) and leads
    it back out of the lane."""
    from deadlock_cbf.detour import REACH
    from deadlock_cbf.routing import Router

    sc = corridor_hold(scale)
    x, parked = np.array([-1.205, 0.025]) * scale, np.array([0.825, -0.079]) * scale
    router = Router(sc.goals[:1], sc.radii[:1], np.concatenate([sc.obstacles_x, parked[None]]),
                    np.concatenate([sc.obstacles_r, [scale]]), x[None], posts=True)
    assert not router.reaches(x)
    assert router.reaches(x, REACH * scale)
    goals = router.goals(x[None])[0]
    assert goals[0] < x[0], "the plan leads back out of the lane, not on through the parked agent"


@settings(max_examples=10, deadline=None)
@given(scale=st.floats(0.2, 5.0), seed=st.integers(0, 10**6), away=st.floats(1.05, 3.0))
def test_a_detour_holds_while_the_agents_it_planned_round_hold_their_places(scale, seed, away):
    """The traveller at the corridor's mouth plans round the agent parked in it. While that agent stays (or moves
    within LEFT of its place), or once the traveller is far from the place, the detour holds; when it has left its
    place (beyond LEFT r_j) while the traveller stands beside it, the traveller plans anew at once — the agent now
    on its way (not at rest), nothing is left to plan round and the traveller steers by its route again."""
    sc, p = corridor_hold(scale), _params(seed % 1000, scale)
    rng = np.random.default_rng(seed)
    mouth, place = np.array([-3.1, 0.0]) * scale, sc.goals[1]
    x = np.stack([mouth, place])
    det = plan(observed(x, sc.goals, sc.radii, np.zeros((2, 2))), 0, sc.goals[0], sc.obstacles_x, sc.obstacles_r,
               p.gamma, p.stall_speed)
    assert det is not None and len(det.held_x) == 1

    def after(x1, u1, x0=mouth):
        obs = observed(np.stack([x0, x1]), sc.goals, sc.radii, np.stack([np.zeros(2), u1]))
        clock, out = detour_step(np.zeros(2), (det, None), obs, np.zeros(2), sc.goals,
                                 lambda i: (sc.obstacles_x, sc.obstacles_r), 0.05, 10.0, p.gamma, p.stall_speed)
        return left(obs, 0, det), out

    turn = rng.uniform(0, 2 * np.pi)
    offset = np.array([np.cos(turn), np.sin(turn)]) * scale
    still, out = after(place + 0.9 * LEFT * offset, np.zeros(2))
    assert not still and out[0] is det, "within LEFT of its place it holds it"
    fast = np.array([2.0 * p.gamma * scale, 0.0])
    gone, out = after(place + away * LEFT * offset, fast)
    assert gone and out == (), "it left its place beside the traveller: planned anew, nothing at rest, no detour"
    far, out = after(place + away * LEFT * offset, fast, x0=mouth - np.array([LOCAL + 4.0, 0.0]) * scale)
    assert not far and out[0] is det, "the traveller far from the place: the plan is kept"
