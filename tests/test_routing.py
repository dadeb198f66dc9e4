"""Geodesic routing (deadlock_cbf.routing): the routed goal is the goal wherever it is in sight, the length of the
shortest path round the obstacles otherwise, and it takes agents round corners that trap the straight-line CLF."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from conftest import drive_agents, random_params
from deadlock_cbf import Controller, InvalidParameterError, Params, compute_metrics, preset, simulate
from deadlock_cbf.agent import Agent
from deadlock_cbf.classes import bent_corridor, wall
from deadlock_cbf.routing import GRID_CLEARANCE, WALL, Router, closed_map, segment_clearance, walls
from deadlock_cbf.scenarios import Scenario


def _fence(scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A wall of discs (radius 0.5) along x = 0 from y = −20 to y = 3, in units of ``scale``."""
    ox = wall([0.0, -20.0], [0.0, 3.0]) * scale
    return ox, np.full(len(ox), 0.5 * scale)


def _around_the_end(a: np.ndarray, b: np.ndarray, c: np.ndarray, radius: float) -> float:
    """Length of the shortest path from a to b round the disc (c, radius) over its top (a, b below and either side)."""
    ca, cb = a - c, b - c
    da, db = np.linalg.norm(ca), np.linalg.norm(cb)
    gap = math.atan2(ca[0], -ca[1]) - math.atan2(cb[0], -cb[1])  # the angle between them through the bottom
    arc = 2 * math.pi - abs(gap) - math.acos(radius / da) - math.acos(radius / db)
    return math.sqrt(da**2 - radius**2) + math.sqrt(db**2 - radius**2) + radius * arc


def test_segment_clearance_against_points():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    c, r = rng.normal(size=(7, 2)), rng.uniform(0.1, 0.3, 7)
    t = np.linspace(0, 1, 20001)
    dense = a[:, None] + t[None, :, None] * (b - a)[:, None]
    brute = (np.linalg.norm(dense[:, :, None] - c[None, None], axis=-1) - r).min(axis=(1, 2))
    np.testing.assert_allclose(segment_clearance(a, b, c, r), brute, atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.2, 3.0), st.floats(-4.0, 4.0), st.floats(-4.0, 4.0))
def test_goal_in_sight_is_the_goal_exactly(scale, y0, y1):
    """Where the segment to the goal clears the map, the routed goal is the goal (nothing changes)."""
    ox, orad = _fence(scale)
    goals = np.array([[-3.0 * scale, y1 * scale]])
    router = Router(goals, np.array([0.7 * scale]), ox, orad)
    x = np.array([[-8.0 * scale, y0 * scale]])
    np.testing.assert_array_equal(router.goals(x), goals)


@pytest.mark.parametrize("scale", [0.1, 1.0, 4.0])
def test_routed_goal_is_the_shortest_path_length_ahead(scale):
    """Behind the fence the routed goal lies the geodesic distance ahead, pointing round the fence's end."""
    ox, orad = _fence(scale)
    r = 0.8 * scale
    a, b = np.array([-6.0, -1.0]) * scale, np.array([5.0, 0.5]) * scale
    router = Router(b[None], np.array([r]), ox, orad, points=a[None])
    g = router.goals(a[None])[0]
    exact = _around_the_end(a, b, ox[-1], orad[-1] + GRID_CLEARANCE * r)
    assert np.linalg.norm(g - a) == pytest.approx(exact, rel=0.03)
    heading = (g - a) / np.linalg.norm(g - a)
    tangent = ox[-1] - a  # the direction to the fence's end, turned out to its tangent
    assert heading[1] > 0 and np.arctan2(heading[1], heading[0]) > np.arctan2(tangent[1], tangent[0]) - 0.05


def _behind_the_fence(scale: float, flip: float) -> Scenario:
    ox, orad = _fence(scale)
    ox = ox * [1.0, flip]
    return Scenario(name="fence", starts=np.array([[-6.0, -2.0 * flip]]) * scale,
                    goals=np.array([[6.0, -2.0 * flip]]) * scale, radii=np.array([scale]), obstacles_x=ox,
                    obstacles_r=orad, steps=1200)


@pytest.mark.parametrize("method", ["clf-cbf", "deadlock-resolution", "adaptive"])
@pytest.mark.parametrize("scale, flip", [(0.1, 1.0), (1.0, -1.0), (3.0, 1.0)])
def test_routing_leads_round_the_fence_the_straight_line_stops_at(method, scale, flip):
    sc = _behind_the_fence(scale, flip)
    p = random_params(np.random.default_rng(11), "roundabout")
    routed = compute_metrics(simulate(sc, Controller(method, p), stop_when_settled=True))
    assert routed["all_reached"] and routed["collisions"] == 0
    if method == "clf-cbf":  # the straight line stops at the fence (the roundabout's escape may get round it)
        straight = simulate(sc, Controller(method, p.replace(route="none")), stop_when_settled=True)
        assert not compute_metrics(straight)["all_reached"]


@pytest.mark.parametrize("method", ["clf-cbf", "adaptive"])
def test_one_agent_round_a_bend(method):
    sc = bent_corridor(8, seed=4)
    alone = Scenario(name="bend", starts=sc.starts[:1], goals=sc.goals[:1], radii=sc.radii[:1],
                     obstacles_x=sc.obstacles_x, obstacles_r=sc.obstacles_r, steps=1500, params=sc.params)
    m = compute_metrics(simulate(alone, Controller(method, Params(**sc.params)), stop_when_settled=True))
    assert m["all_reached"] and m["collisions"] == 0


def test_agents_route_like_the_simulator():
    """Agents on either side of the fence driven through their own Agent with the static map reproduce simulate()
    (their routed goals and commands), and the routes matter (the goals are hidden)."""
    ox, orad = _fence()
    sc = Scenario(name="fence", starts=np.array([[-6.0, -2.0], [6.0, -5.0]]),
                  goals=np.array([[6.0, -2.5], [-6.0, -5.5]]), radii=np.array([1.0, 0.8]), obstacles_x=ox,
                  obstacles_r=orad, steps=200)
    p = random_params(np.random.default_rng(5), "roundabout")
    ctl = Controller("adaptive", p)
    steps = 200
    traj = simulate(sc, ctl, steps=steps)
    hidden: list[bool] = []

    def count(agents, x):
        hidden.extend(not np.allclose(a.routed_goal(xi), a.goal) for a, xi in zip(agents, x))

    drive_agents(sc, ctl, steps, 1e-10, traj, count)
    assert sum(hidden) > 50


def test_walls_are_on_the_map_posts_are_not():
    """Clusters longer than WALL radii (a fence, discs too close for the agent to pass between) are routed round;
    a post of the agent's size, or a row of posts it fits between, is left to the local controller."""
    rng = np.random.default_rng(2)
    r = rng.uniform(0.5, 2.0)
    ox, orad = _fence(r)
    assert walls(ox, orad, r).all()
    posts = np.array([[0.0, 0.0], [3.05 * r, 0.0], [6.1 * r, 0.0]])  # a way just over 2r between posts of radius r/2
    assert not walls(posts, np.full(3, 0.5 * r), r).any()
    big, edge = np.array([[0.0, 0.0]]), WALL * r / (2.0 * math.sqrt(2.0))  # a disc's box diagonal is 2√2 R
    assert walls(big, np.array([1.02 * edge]), r).all() and not walls(big, np.array([0.98 * edge]), r).any()
    router = Router(np.array([[5.0 * r, 0.0]]), np.array([r]), posts, np.full(3, 0.5 * r))
    assert not router.active


@pytest.mark.parametrize("scale", [0.3, 1.0, 2.5])
def test_a_gap_narrower_than_the_agent_is_closed_on_its_map(scale):
    """A post beside a wall's end: a gap narrower than the agent's diameter is closed on the map by a filler disc, the
    routed goal leads round the post (a route longer than the straight line) and an agent gets home that way; a gap
    wider than the diameter stays open, and the goal beyond it is in sight."""
    r = scale
    ox, orad = _fence(r)  # x = 0, from y = −20r to 3r
    top = float(ox[:, 1].max() + orad.max())
    for gap, closed in ((1.5 * r, True), (2.6 * r, False)):
        post_r = 0.9 * r
        post = np.array([[0.0, top + gap + post_r]])
        allx, allr = np.concatenate([ox, post]), np.concatenate([orad, [post_r]])
        on_map = walls(allx, allr, r)
        assert on_map[-1] == closed  # the post joins the wall's cluster only when the agent cannot pass between
        wx, wr = closed_map(allx, allr, r)
        fillers = wx[on_map.sum():]
        assert (len(fillers) > 0) == closed
        if closed:  # each filler sits in the gap: between the wall's end and the post
            assert np.all((fillers[:, 1] > top - 1e-9) & (fillers[:, 1] < top + gap + 1e-9))
        start, goal = np.array([-6.0 * r, top + 0.5 * gap]), np.array([6.0 * r, top + 0.5 * gap])
        routed = Router(goal[None], np.array([r]), allx, allr, points=start[None]).goals(start[None])[0]
        if closed:
            assert np.linalg.norm(routed - start) > 13.0 * r
            sc = Scenario(name="post-by-a-wall", starts=start[None], goals=goal[None], radii=np.array([r]),
                          obstacles_x=allx, obstacles_r=allr, steps=1200)
            assert compute_metrics(simulate(sc, Controller("adaptive"), stop_when_settled=True))["all_reached"]
        else:
            assert np.array_equal(routed, goal)


@pytest.mark.parametrize("scale", [0.3, 1.0, 2.5])
def test_an_agent_in_a_closed_gaps_mouth_is_routed_out(scale):
    """An agent standing in the mouth of a gap its map closes (its centre within the filler's clearance, where the
    route reaches no cell) steers out of the mouth and round, not at its goal through the gap it cannot pass: the
    routed goal lies away from the filler, as far as the route is long, and plain CLF-CBF gets home from there."""
    r = scale
    ox, orad = _fence(r)
    top = float(ox[:, 1].max() + orad.max())
    gap, post_r = 1.5 * r, 0.9 * r  # the gap of the test above that the map closes
    allx, allr = np.concatenate([ox, [[0.0, top + gap + post_r]]]), np.concatenate([orad, [post_r]])
    filler = closed_map(allx, allr, r)[0][-1]
    x, goal = np.array([-1.0 * r, top + 0.5 * gap]), np.array([6.0 * r, top + 0.5 * gap])
    assert np.min(np.linalg.norm(allx - x, axis=1) - allr) > r  # clear of every disc: the agent can stand here
    assert np.linalg.norm(x - filler) < 0.5 * gap + GRID_CLEARANCE * r  # but no cell of the route is free here
    routed = Router(goal[None], np.array([r]), allx, allr, points=x[None]).goals(x[None])[0]
    assert np.dot(routed - x, x - filler) > 0.0  # out of the mouth, not into the gap
    assert np.linalg.norm(routed - x) > 1.4 * np.linalg.norm(goal - x)  # the length of the route round the post
    sc = Scenario(name="closed-gap-mouth", starts=x[None], goals=goal[None], radii=np.array([r]), obstacles_x=allx,
                  obstacles_r=allr, steps=1200)
    assert compute_metrics(simulate(sc, Controller("clf-cbf"), stop_when_settled=True))["all_reached"]


def _saddle(r: float, gap: float, rb: float, angle: float, side: float, offset: float):
    """Two posts (radii 1.4r and rb) whose surfaces are ``gap`` apart — a cluster the map keeps, its gap closed —
    turned by ``angle``, and an agent of radius r standing in the gap ``offset`` off its narrowest point on ``side``
    (±1), its goal 8r away on the other side: (posts x, posts r, agent x, goal)."""
    c, s = math.cos(angle), math.sin(angle)
    turn = np.array([[c, -s], [s, c]])
    ra = 1.4 * r
    ox = np.array([[0.0, 0.0], [0.0, ra + gap + rb]]) @ turn.T
    x = np.array([side * offset, ra + 0.5 * gap]) @ turn.T
    goal = np.array([-side * 8.0 * r, ra + 0.5 * gap]) @ turn.T
    return ox, np.array([ra, rb]), x, goal


@settings(max_examples=40, deadline=None)
@given(scale=st.floats(0.2, 4.0), narrow=st.floats(0.0005, 0.1), rb=st.floats(0.5, 1.2), angle=st.floats(0, 6.3),
       side=st.sampled_from([-1.0, 1.0]), extra=st.floats(0.01, 0.5))
def test_an_agent_at_a_closed_gaps_narrowest_point_is_routed_out_the_way_it_came(scale, narrow, rb, angle, side,
                                                                                  extra):
    """An agent that has slid into a gap a little narrower than itself stands just off the gap's narrowest point,
    on the side it came in by — there the route reaches no cell, and the nearest reached cell (the field's way out)
    can lie on either side.  The routed goal leads out on the agent's own side, never on through the gap it cannot
    pass (measured in an obstacle field: an agent 0.05 % too wide for such a gap, steered on through it, stood
    there 100 s)."""
    r = scale
    gap = (2.0 - narrow) * r
    ox, orad, x0, _ = _saddle(r, gap, rb * r, angle, side, 0.0)
    ra = orad[0]
    # the least offset at which the agent clears both posts, and a little more
    need = max(math.sqrt(max((ra + r) ** 2 - (ra + 0.5 * gap) ** 2, 0.0)),
               math.sqrt(max((rb * r + r) ** 2 - (rb * r + 0.5 * gap) ** 2, 0.0)))
    ox, orad, x, goal = _saddle(r, gap, rb * r, angle, side, need + extra * r)
    assert np.min(np.linalg.norm(ox - x, axis=1) - orad) >= r  # the agent can stand there
    filler = closed_map(ox, orad, r)[0][2:]
    assert len(filler) == 1 and np.linalg.norm(x - filler[0]) < 0.5 * gap + GRID_CLEARANCE * r  # in the mouth
    routed = Router(goal[None], np.array([r]), ox, orad, points=x[None]).goals(x[None])[0]
    assert np.dot(routed - x, x - x0) > 0.0  # out on its own side
    assert np.linalg.norm(routed - x) > np.linalg.norm(goal - x)  # as far as the way round is long


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_out_of_a_closed_gaps_narrowest_point_in_3d(side):
    """The same between two spheres: the way out is straight out of the filler on the agent's side (any d)."""
    r, gap, ra, rb = 0.8, 1.999 * 0.8, 1.12, 0.56
    ox, orad = np.array([[0.0, 0.0, 0.0], [0.0, ra + gap + rb, 0.0]]), np.array([ra, rb])
    assert len(closed_map(ox, orad, r)[1]) == 3  # the two spheres and the filler between them
    x, goal = np.array([side * 0.05 * r, ra + 0.5 * gap, 0.02 * r]), np.array([-side * 8.0 * r, ra + 0.5 * gap, 0.0])
    routed = Router(goal[None], np.array([r]), ox, orad, points=x[None]).goals(x[None])[0]
    assert np.sign(routed[0] - x[0]) == side and np.linalg.norm(routed - x) > np.linalg.norm(goal - x)


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_plain_clf_cbf_gets_out_of_a_closed_gaps_narrowest_point(side):
    """From the narrowest point of a gap 0.05 % narrower than the agent (the obstacle-field case above), plain
    CLF-CBF — which has no rotation to turn it out — goes back the way it came and round the posts to its goal."""
    r = 1.0
    gap = 1.999 * r
    ox, orad, x, goal = _saddle(r, gap, 0.7, 0.3, side, 0.06)
    assert np.min(np.linalg.norm(ox - x, axis=1) - orad) >= r
    sc = Scenario(name="closed-gap-saddle", starts=x[None], goals=goal[None], radii=np.array([r]), obstacles_x=ox,
                  obstacles_r=orad, steps=1200)
    assert compute_metrics(simulate(sc, Controller("clf-cbf"), stop_when_settled=True))["all_reached"]


def test_route_parameter():
    assert preset("paper").route == "none" and preset("roundabout").route == "geodesic"
    with pytest.raises(InvalidParameterError, match="route must be one of"):
        Params(route="astar")
    from deadlock_cbf import InvalidInputError

    with pytest.raises(InvalidInputError, match="static_map"):
        Agent(Controller(), goal=[1.0, 0.0], radius=1.0, static_map=[[0.0, 0.0]])  # type: ignore[arg-type]


@settings(max_examples=30, deadline=None)
@given(scale=st.floats(0.3, 3.0), ahead=st.floats(0.1, 0.3), behind=st.floats(0.05, 0.2), dy=st.floats(-0.05, 0.05))
def test_an_agent_just_short_of_a_goal_beside_a_closed_gap_is_routed_to_it(scale, ahead, behind, dy):
    """A goal just outside a closed gap's clearance, the agent between it and the gap (where no cell of the route
    is free): the routed goal leads to the goal, and at the goal it is the goal.  The field's differences next to
    the goal straddle the distance's apex; one-sided next to the blocked cells they pointed away from it (measured
    in an obstacle field: an agent 0.34 radii short of its goal routed away from it, stood there 95 s)."""
    r = scale
    ox, orad = _fence(r)
    top = float(ox[:, 1].max() + orad.max())
    gap, post_r = 1.5 * r, 0.9 * r
    allx, allr = np.concatenate([ox, [[0.0, top + gap + post_r]]]), np.concatenate([orad, [post_r]])
    filler = closed_map(allx, allr, r)[0][-1]
    clear = 0.5 * gap + GRID_CLEARANCE * r  # within it no cell of the route is free
    goal = filler + np.array([-(clear + ahead * r), dy * r])
    x = filler + np.array([-(clear - behind * r), dy * r])
    for p in (x, goal):  # both clear of every disc: the agent can stand there
        assert np.min(np.linalg.norm(allx - p, axis=1) - allr) > r
    router = Router(goal[None], np.array([r]), allx, allr, points=x[None])
    routed = router.goals(x[None])[0]
    assert np.dot(routed - x, goal - x) > 0.5 * np.linalg.norm(routed - x) * np.linalg.norm(goal - x)
    np.testing.assert_array_equal(router.goals(goal[None]), goal[None])
    sc = Scenario(name="short-of-the-goal", starts=x[None], goals=goal[None], radii=np.array([r]), obstacles_x=allx,
                  obstacles_r=allr, steps=1200)
    assert compute_metrics(simulate(sc, Controller("clf-cbf"), stop_when_settled=True))["all_reached"]


@pytest.mark.parametrize("scale", [0.5, 1.0, 3.0])
def test_a_goal_the_map_closes_round_is_still_routed_to(scale):
    """A goal in front of a corner whose mouth (1.92 radii between a disc of each wall) the map closes: the disc fits
    there (clear of every wall disc by 1.10 radii), but the filler covers it and no free cell of the grid borders
    the goal's sphere.  The fast marching had no zero level set and the Router raised skfmm's ValueError (measured:
    the two-rooms layout N = 24, instance 110, crashed at its start); the goal's own neighbourhood is freed, and the
    agent is routed home."""
    r = scale
    ox = np.concatenate([wall([0.0, 9.0], [15.0, 9.0]), wall([14.9, 9.0], [14.9, 0.0])]) * r
    orad = np.full(len(ox), 0.5 * r)
    goal, start = np.array([13.3, 7.3]) * r, np.array([5.0, 3.0]) * r
    assert np.min(np.linalg.norm(ox - goal, axis=1) - orad) > 1.1 * r
    fx, fr = closed_map(ox, orad, r)[0][len(ox):], closed_map(ox, orad, r)[1][len(ox):]
    assert np.any(np.linalg.norm(fx - goal, axis=1) < fr)  # the goal lies inside the corner's filler
    router = Router(goal[None], np.array([r]), ox, orad, points=start[None])
    assert router.reaches(start)
    sc = Scenario(name="goal-by-a-closed-corner", starts=start[None], goals=goal[None], radii=np.array([r]),
                  obstacles_x=ox, obstacles_r=orad, steps=1200)
    for method in ("clf-cbf", "adaptive"):
        assert compute_metrics(simulate(sc, Controller(method), stop_when_settled=True))["all_reached"], method


@settings(max_examples=150, deadline=None)
@given(xr=st.floats(14.6, 15.3), tilt=st.floats(-0.3, 0.3), gx=st.floats(12.0, 14.5), gy=st.floats(6.5, 8.0),
       scale=st.floats(0.2, 5.0))
def test_every_goal_the_disc_fits_at_is_routed_to(xr, tilt, gx, gy, scale):
    """Two walls meeting at a corner (the second at x ≈ ``xr``, tilted), a goal anywhere the disc fits near the corner:
    the Router builds (no fast-marching error) and routes an agent at its goal to the goal itself."""
    r = scale
    ox = np.concatenate([wall([0.0, 9.0], [15.0, 9.0]), wall([xr, 9.0], [xr + tilt, 0.0])]) * r
    orad = np.full(len(ox), 0.5 * r)
    goal = np.array([gx, gy]) * r
    assume(np.min(np.linalg.norm(ox - goal, axis=1) - orad) > 1.001 * r)
    router = Router(goal[None], np.array([r]), ox, orad, points=np.array([[5.0, 3.0]]) * r)
    np.testing.assert_array_equal(router.goals(goal[None]), goal[None])
