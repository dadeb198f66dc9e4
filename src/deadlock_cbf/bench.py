"""``deadlock-cbf bench``: speed of the project against the routes a user would otherwise take, side by side.

Everything is measured in one run on the same instances; each figure is a median over repeats.  Peers whose
package is missing (``pip install 'deadlock-cbf[bench]'``) are reported as skipped.

1. per-agent solve of the QP of Eq. 20 (paper formulation, ζ = 1, one auxiliary row per neighbour) for 3, 11 and
   49 neighbours: the project's compiled kernel given the rows (like every peer; 40 agents per call), its batched
   rows + solve, its per-robot interface ``Controller.command`` (alone, and with the construction and validation
   of the ``Observation``), daqp's native API, qpsolvers + OSQP (the authors' stack), qpsolvers + daqp, cvxpy with
   Parameters, cvxopt; with the largest deviation of each route's command from a tight reference (clarabel,
   tolerances 1e-12 where it converges, else daqp at primal 1e-10 / dual 1e-12);
2. a whole ``adaptive`` step with N = 1000 (sensing radius: ≈ 10 neighbours): the project's batched step against
   a per-agent loop over each peer (the loop's solve time measured on a subset of agents and scaled to N);
3. scaling of the full step from N = 10 to 10 000, with the exponent fitted between 1 000 and 10 000 (a sparse
   grid snapshot);
4. the dense crowd users run, over many steps, side by side with ORCA, with the per-stage split
   (:mod:`deadlock_cbf.crowd_bench`).
"""

from __future__ import annotations

import importlib.util
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from .batched import solve_qp_batch
from .controller import Controller
from .crowd_bench import crowd_bench, format_crowd
from .observation import Observation
from .params import preset
from .qp import QPBatch
from .rotation import rot2
from .scenarios import Scenario
from .sensing import observe
from .simulator import initial_state, step

__all__ = ["run_bench", "format_report"]

Array = np.ndarray

#: the route the per-agent ratios are taken against (like the peers, it is given the QP rows)
SOLVE_ONLY = "deadlock-cbf kernel, rows given (solve only)"


def _median_time(fn: Callable[[], Any], repeat: int = 7, number: int = 1) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t) / number)
    return float(np.median(times))


def _instances(k: int, count: int, seed: int = 0, method: str = "deadlock-resolution"
               ) -> tuple[Controller, Any, QPBatch]:
    """``count`` agents, each with k neighbours near contact; paper formulation, Eq. 20 with its auxiliary rows."""
    rng = np.random.default_rng(seed)
    reach = float(np.sqrt(4.1**2 + 9.0 * k))  # room for k discs of radius 2 around the centre one
    pts: list[Array] = []
    for a in range(count):
        c = np.array([3.0 * reach * a, 0.0])
        cluster = [c]
        while len(cluster) < k + 1:
            r, t = rng.uniform(4.1, reach), rng.uniform(0, 2 * np.pi)
            q = c + r * np.array([np.cos(t), np.sin(t)])
            if all(np.linalg.norm(q - o) >= 4.1 for o in cluster):
                cluster.append(q)
        pts.extend(cluster)
    x = np.array(pts)
    n = x.shape[0]
    goal = x + rng.normal(0, 10, x.shape)
    Q = rot2(rng.uniform(0.0, 1.0, n))
    u_last = rng.normal(0, 2, x.shape)
    p = preset("paper").replace(psi_width=30.0, sensing_radius=reach + 0.5)
    ctl = Controller(method, p)
    obs = observe(x, goal, np.full(n, 2.0), Q, u_last, sensing_radius=p.sensing_radius)
    sub = _take(obs, np.arange(0, n, k + 1))  # the central agents only
    return ctl, sub, ctl.build(sub)


def _take(obs: Any, idx: Array) -> Any:
    from .observation import ObservationBatch

    return ObservationBatch(**{f: None if getattr(obs, f) is None else getattr(obs, f)[idx]  # type: ignore[arg-type]
                               for f in obs.__dataclass_fields__})


#: a peer's solve of min ½zᵀHz + fᵀz s.t. Az ≤ b, given (dense H, f, A, b, lower bounds of Az, daqp senses)
Solve = Callable[[Array, Array, Array, Array, Array, Array], Any]


def _peer_solvers() -> dict[str, Solve | None]:
    """Per-QP solve functions of the peer routes (None where the package is missing)."""
    peers: dict[str, Solve | None] = {}
    have = {m: importlib.util.find_spec(m) is not None for m in ("daqp", "qpsolvers", "osqp", "cvxpy", "cvxopt")}
    if have["daqp"]:
        import daqp

        peers["daqp native"] = lambda H, f, A, b, lo, sense: daqp.solve(H, f, A, b, lo, sense)[0]
    else:
        peers["daqp native"] = None
    if have["qpsolvers"] and have["osqp"]:
        import qpsolvers

        peers["qpsolvers + OSQP"] = lambda H, f, A, b, *_: qpsolvers.solve_qp(
            H, f, A, b, solver="osqp", eps_abs=1e-9, eps_rel=1e-9, polish=True, max_iter=100_000)
    else:
        peers["qpsolvers + OSQP"] = None
    if have["qpsolvers"] and have["daqp"]:
        import qpsolvers

        peers["qpsolvers + daqp"] = lambda H, f, A, b, *_: qpsolvers.solve_qp(H, f, A, b, solver="daqp")
    else:
        peers["qpsolvers + daqp"] = None
    peers["cvxpy (Parameters)"] = _cvxpy_route() if have["cvxpy"] else None
    if have["cvxopt"]:
        import cvxopt
        from cvxopt import solvers as cvs

        cvs.options["show_progress"] = False
        cvs.options["abstol"], cvs.options["reltol"], cvs.options["feastol"] = 1e-10, 1e-10, 1e-10

        def _cvxopt(H: Array, f: Array, A: Array, b: Array, *_: Array) -> Array:
            sol = cvs.qp(cvxopt.matrix(H), cvxopt.matrix(f), cvxopt.matrix(A), cvxopt.matrix(b))
            return np.array(sol["x"]).ravel()

        peers["cvxopt solvers.qp"] = _cvxopt
    else:
        peers["cvxopt solvers.qp"] = None
    return {name: None if fn is None else _failures_as_none(fn) for name, fn in peers.items()}


def _failures_as_none(fn: Solve) -> Solve:
    """A peer whose solve raises (e.g. cvxpy's SolverError) returns None, which the report counts as failed."""
    def solve(*args: Array) -> Any:
        try:
            return fn(*args)
        except Exception:  # noqa: BLE001 - any peer failure is a failed solve, reported as such
            return None

    return solve


def _cvxpy_route() -> Solve:
    import cvxpy as cp

    cache: dict[tuple[int, int], Any] = {}

    def solve(H: Array, f: Array, A: Array, b: Array, *_: Array) -> Array:
        key = A.shape
        if key not in cache:  # a Parameter-based problem per shape, re-solved with new data (typical research code)
            z = cp.Variable(A.shape[1])
            Hs, fp, Ap, bp = cp.Parameter(A.shape[1], nonneg=True), cp.Parameter(A.shape[1]), cp.Parameter(key), \
                cp.Parameter(A.shape[0])
            prob = cp.Problem(cp.Minimize(0.5 * cp.sum(cp.multiply(Hs, cp.square(z))) + fp @ z), [Ap @ z <= bp])
            cache[key] = (prob, z, Hs, fp, Ap, bp)
        prob, z, Hs, fp, Ap, bp = cache[key]
        Hs.value, fp.value, Ap.value, bp.value = np.diag(H), f, A, b
        prob.solve(solver=cp.CLARABEL if "CLARABEL" in cp.installed_solvers() else None)
        return np.asarray(z.value)

    return solve


def _reference(H: Array, f: Array, A: Array, b: Array) -> Array:
    """The tight reference solution: clarabel at 1e-12 where it converges, else daqp at primal 1e-10 / dual 1e-12
    (an active-set method, exact to round-off); NaN where neither solves it (no route is compared there)."""
    from .solvers import OPTIMAL, _clarabel, _daqp

    for solve in (lambda: _clarabel(H, f, A, b, tol=1e-12), lambda: _daqp(H, f, A, b)):
        z, _, status = solve()
        if status == OPTIMAL:
            return z
    return np.full(H.shape, np.nan)


def _rows(qp: QPBatch, i: int) -> tuple[Array, Array, Array, Array]:
    """Agent i's present rows, each scaled to unit norm — what every route solves (the kernel scales the same way)."""
    m = qp.present[i]
    A, b = qp.A[i, m], qp.b[i, m]
    norm = np.linalg.norm(A, axis=1)
    keep = norm > 1e-300
    return qp.H_diag[i], qp.f[i], A[keep] / norm[keep, None], b[keep] / norm[keep]


def _peer_args(qp: QPBatch, i: int) -> tuple[Array, ...]:
    """Agent i's QP as the peers take it, prepared once outside the timing: dense H, f, A, b, −∞ lower bounds of
    Az and daqp's constraint senses (so that daqp's native call does no conversion)."""
    H, f, A, b = _rows(qp, i)
    return (np.diag(H), f, np.ascontiguousarray(A), b, np.full(b.shape, -1e30), np.zeros(b.shape, dtype=np.int32))


def per_agent(ks: tuple[int, ...] = (3, 11, 49), count: int = 40) -> dict[str, Any]:
    """Median µs per agent-solve and max |Δu| against the tight reference, per route and neighbour count."""
    peers = _peer_solvers()
    out: dict[str, Any] = {}
    for k in ks:
        ctl, obs, qp = _instances(k, count)
        ref = np.array([_reference(*_rows(qp, i)) for i in range(count)])
        row: dict[str, Any] = {}
        fast = ctl.command_batch(obs, validate=False)
        valid = np.isfinite(ref[:, 0]) & ~fast.fallback  # a solvable QP, no Remark-3 fallback
        z, _, _ = solve_qp_batch(qp.H_diag, qp.f, qp.A, qp.b, qp.present)
        row[SOLVE_ONLY] = (
            _median_time(lambda: solve_qp_batch(qp.H_diag, qp.f, qp.A, qp.b, qp.present), number=20) / count * 1e6,
            float(np.max(np.abs(z[valid, :2] - ref[valid, :2]), initial=0.0)),
        )
        row["deadlock-cbf batched rows + solve"] = (
            _median_time(lambda: ctl.command_batch(obs, validate=False), number=20) / count * 1e6,
            float(np.max(np.abs(fast.u[valid] - ref[valid, :2]), initial=0.0)),
        )
        row["instances compared (solvable, no fallback)"] = (float(valid.sum()), float(count))
        i0 = int(np.flatnonzero(valid)[0]) if valid.any() else 0
        o = _observation(obs, i0)
        cmd = ctl.command(o)
        err = float(np.max(np.abs(cmd.u - ref[i0, :2])))
        row["deadlock-cbf Controller.command (one robot)"] = (
            _median_time(lambda: ctl.command(o), number=200) * 1e6, err)
        fields = {f: getattr(o, f) for f in ("x", "goal", "radius", "Q", "u_last", "neighbor_x", "neighbor_radius",
                                             "neighbor_u")}
        row["deadlock-cbf Observation(...) + Controller.command"] = (
            _median_time(lambda: ctl.command(Observation(**fields)), number=200) * 1e6, err)
        for name, fn in peers.items():
            if fn is None:
                row[name] = None
                continue
            args = [_peer_args(qp, i) for i in range(count)]
            sols = [_as_solution(fn(*a), qp.H_diag.shape[1]) for a in args]
            errs = np.array([np.max(np.abs(s[:2] - r[:2])) for s, r, ok in zip(sols, ref, valid) if ok])
            err = float(np.max(errs, initial=0.0))  # NaN when some solve failed: reported, not hidden
            sub = range(min(count, 10))
            t = _median_time(lambda: [fn(*args[i]) for i in sub], repeat=5) / len(sub)
            row[name] = (t * 1e6, err)
        out[str(k)] = row
    return out


def _as_solution(z: Any, n: int) -> Array:
    """A peer's solution as a vector; a failed solve (None) becomes NaN, which the error maximum reports."""
    arr = None if z is None else np.asarray(z, dtype=object)
    if arr is None or arr.size != n or any(v is None for v in arr.ravel()):
        return np.full(n, np.nan)
    return arr.astype(float).reshape(n)


def _observation(obs: Any, i: int) -> Observation:
    m = obs.mask[i] & ~obs.other_static[i]
    return Observation(x=obs.x[i], goal=obs.goal[i], radius=float(obs.radius[i]), Q=obs.Q[i], u_last=obs.u_last[i],
                       neighbor_x=obs.other_x[i, m], neighbor_radius=obs.other_radius[i, m],
                       neighbor_u=obs.other_u[i, m])


def _grid_scenario(n: int, spacing: float = 5.0) -> Scenario:
    side = int(np.ceil(np.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n] * spacing
    rng = np.random.default_rng(0)
    return Scenario(name=f"grid-{n}", starts=g + rng.uniform(-0.3, 0.3, g.shape), goals=g[::-1].copy(),
                    radii=np.full(n, 2.0))


def full_step(ns: tuple[int, ...] = (10, 100, 1000, 3000, 10000), preset_name: str = "roundabout") -> dict[str, Any]:
    """Median ms of a full adaptive step (neighbours + rows + solve + integrate) per N; grid, r_s = 8."""
    out: dict[str, Any] = {}
    for n in ns:
        sc = _grid_scenario(n)
        ctl = Controller("adaptive", preset(preset_name).replace(sensing_radius=8.0, u_max=40.0))
        st = initial_state(sc, ctl)
        st, _ = step(sc, st, ctl)
        k = observe(st.x, sc.goals, sc.radii, st.Q, st.u_last, sensing_radius=8.0).mask.shape[1]
        out[str(n)] = {"ms": _median_time(lambda: step(sc, st, ctl), repeat=7 if n <= 3000 else 3) * 1e3,
                       "max_neighbors": int(k)}
    ns_fit = [n for n in ns if n >= 1000]
    if len(ns_fit) >= 2:
        t = [out[str(n)]["ms"] for n in ns_fit]
        out["exponent_1000_10000"] = float(np.polyfit(np.log(ns_fit), np.log(t), 1)[0])
    return out


def step_vs_loops(n: int = 1000, subset: int = 50) -> dict[str, Any]:
    """The batched step at N = n against per-agent loops over the peers, like for like.

    Every route pays the same sensing, observation gather and row building (the project's compiled rows, timed
    as ``pipeline``) and the same integration; the peers then solve each agent's scaled rows in a Python loop
    (timed on ``subset`` agents and scaled to N), the project in its batched kernel.
    """
    sc = _grid_scenario(n)
    ctl = Controller("adaptive", preset("roundabout").replace(sensing_radius=8.0, u_max=40.0))
    st = initial_state(sc, ctl)
    st, _ = step(sc, st, ctl)
    ours = _median_time(lambda: step(sc, st, ctl)) * 1e3

    def pipeline() -> QPBatch:
        obs = observe(st.x, sc.goals, sc.control_radii, st.Q, st.u_last, sensing_radius=8.0)
        return ctl.build(obs)

    base = _median_time(pipeline, repeat=5) * 1e3
    qp = pipeline()
    out: dict[str, Any] = {"deadlock-cbf batched step": ours,
                           "sensing + gather + compiled rows (no solve), every route pays it": base}
    for name, fn in _peer_solvers().items():
        if fn is None:
            out[name] = None
            continue
        idx = range(subset)
        args = [_peer_args(qp, i) for i in idx]
        t = _median_time(lambda: [fn(*a) for a in args], repeat=3) / subset
        out[name] = base + t * n * 1e3
    return out


def run_bench(quick: bool = False, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Every measurement; ``quick`` shrinks the sizes (for tests and smoke runs); ``progress`` gets each stage.
    The peers' warnings (OSQP's infeasibility notes, qpsolvers' matrix conversions, ...) are collected, counted and
    reported once each (``res["peer_warnings"]``), not printed as they come."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = _run_bench(quick, progress or (lambda msg: None))
    counts: dict[str, int] = {}
    for w in caught:
        text = f"{w.category.__name__}: {str(w.message).splitlines()[0] if str(w.message) else ''}"
        counts[text] = counts.get(text, 0) + 1
    res["peer_warnings"] = counts
    return res


def _run_bench(quick: bool, say: Callable[[str], None]) -> dict[str, Any]:
    t0 = time.perf_counter()
    ctl, obs, _ = _instances(3, 2)
    ctl.command_batch(obs)  # JIT warm-up (compiled once, cached on disk)
    warm = time.perf_counter() - t0
    res: dict[str, Any] = {"warmup_s": warm}
    say("per-agent solves (3/11/49 neighbours, every route)")
    res["per_agent_us"] = per_agent((3, 11) if quick else (3, 11, 49), count=6 if quick else 40)
    say("whole step against per-agent loops")
    res["step_vs_loops_ms"] = step_vs_loops(100 if quick else 1000, subset=5 if quick else 50)
    say("scaling of the full step up to N = 10 000")
    res["full_step_ms"] = full_step((10, 100) if quick else (10, 100, 1000, 3000, 10000))
    say("dense crowd over many steps, beside ORCA")
    res["crowd"] = crowd_bench((100, 300) if quick else (1000, 10000), repeat=1 if quick else 3)
    return res


#: a route whose commands differ from the tight reference by more than this is marked, not ranked
ACCURACY = 1e-6


def _cell(v: tuple[float, float] | None, base: float) -> str:
    if v is None:
        return "skipped (not installed)"
    if not np.isfinite(v[1]):
        return f"{v[0]:.1f} µs [some solves failed: not ranked]"
    if v[1] > ACCURACY:
        return f"{v[0]:.1f} µs [{v[1]:.1e}: inaccurate, not ranked]"
    return f"{v[0]:.1f} µs ({v[0] / base:.0f}×) [{v[1]:.1e}]"


def format_report(res: dict[str, Any]) -> str:
    lines = [f"JIT warm-up (first call; cached on disk afterwards): {res['warmup_s']:.2f} s", "",
             "Per-agent solve of Eq. 20 (paper formulation, with its auxiliary rows; every route given the same "
             "unit-norm rows), median µs [max |Δu| vs a tight reference (clarabel 1e-12, else daqp 1e-10); "
             "above 1e-6: not ranked]:"]
    ks = list(res["per_agent_us"])
    names = [n for n in res["per_agent_us"][ks[0]] if not n.startswith("instances")]
    base = {k: res["per_agent_us"][k][SOLVE_ONLY][0] for k in ks}
    lines.append("| route | " + " | ".join(f"{k} neighbours" for k in ks) + " |")
    lines.append("|---" * (len(ks) + 1) + "|")
    for name in names:
        cells = []
        for k in ks:
            v = res["per_agent_us"][k][name]
            cells.append(_cell(v, base[k]))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    counts = [res["per_agent_us"][k]["instances compared (solvable, no fallback)"] for k in ks]
    lines.append("| accuracy compared on (solvable, no fallback) | "
                 + " | ".join(f"{int(c[0])} of {int(c[1])} instances" for c in counts) + " |")
    sv = res["step_vs_loops_ms"]
    ours = sv["deadlock-cbf batched step"]
    lines += ["", "Whole adaptive step, N = 1 000, default formulation (ms; every route: sensing + gather + compiled "
              "rows; peers: + a per-agent Python loop of their solver, the project: + its batched kernel):",
              "| route | ms | ratio to deadlock-cbf |", "|---|---|---|"]
    for name, v in sv.items():
        lines.append(f"| {name} | " + ("skipped | –" if v is None else f"{v:.2f} | {v / ours:.1f}×") + " |")
    fs = res["full_step_ms"]
    lines += ["", "Scaling of the full adaptive step (grid, sensing radius 8):", "| N | max neighbours | ms |",
              "|---|---|---|"]
    for n, v in fs.items():
        if n.isdigit():
            lines.append(f"| {n} | {v['max_neighbors']} | {v['ms']:.2f} |")
    if "exponent_1000_10000" in fs:
        lines.append(f"\nFitted exponent of the step time from N = 1 000 to 10 000: {fs['exponent_1000_10000']:.2f}")
    if "crowd" in res:
        lines += format_crowd(res["crowd"])
    if res.get("peer_warnings"):
        lines += ["", "Warnings raised during the run (peers' solvers, counted, each once):"]
        lines += [f"- {n}× {text}" for text, n in sorted(res["peer_warnings"].items(), key=lambda kv: -kv[1])]
    return "\n".join(lines)
