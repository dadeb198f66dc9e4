"""The ``deadlock-cbf`` command line: ``list``, ``params``, ``run``, ``reproduce``, ``bench``, ``sweep``
(:mod:`deadlock_cbf.sweep`), and the runtime's ``agent``, ``fleet-sim``, ``fleet`` (:mod:`deadlock_cbf.runtime`).

Errors are one line on stderr and exit status 2; no traceback, no half-written output folder.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import warnings
from collections.abc import Sequence

from . import __version__
from .errors import DeadlockCBFError
from .outputs import TERMINATED
from .params import DEFAULT_PRESET, METHODS, PARAM_DOCS, PRESETS

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="deadlock-cbf", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"deadlock-cbf {__version__}")
    ap.add_argument("--debug", action="store_true", help="show the full traceback of an unexpected error")
    sub = ap.add_subparsers(dest="command", required=True)

    sub.add_parser("list", help="list the built-in scenarios")

    pp = sub.add_parser("params", help="print the parameters of a preset with symbols and units")
    pp.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET)
    pp.add_argument("--markdown", action="store_true", help="print the README's table of every parameter")

    rp = sub.add_parser("run", help="simulate one scenario with one method")
    rp.add_argument("scenario", help="built-in name (see 'list') or path to a YAML scenario")
    rp.add_argument("--method", choices=METHODS, required=True)
    rp.add_argument("--preset", choices=sorted(PRESETS), default=None,
                    help=f"parameter preset (default: the scenario's preset:, else {DEFAULT_PRESET!r})")
    rp.add_argument("--agents", type=int, default=None, help="number of agents (built-ins that take N)")
    rp.add_argument("--steps", type=int, default=None, help="number of steps (default: the scenario's)")
    rp.add_argument("--seed", type=int, default=None,
                    help="seeded trial: random rotation + small start jitter (default: exact scenario)")
    rp.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter (repeatable)")
    rp.add_argument("--fault", action="append", metavar="NAME=VALUE",
                    help="a fault of the run (repeatable): sensing_noise, delay, loss, stale_after, dropout, "
                         "noncooperative, noncooperative_speed, seed; see deadlock_cbf.faults")
    rp.add_argument("--robot", default=None, metavar="PROFILE",
                    help="robot profile of every agent (see 'list'), its limits enforced in the QP; 'none' removes "
                         "the scenario's")
    rp.add_argument("--solver", default="numba", help="QP backend: numba (default, batched), daqp, quadprog, clarabel")
    rp.add_argument("--out", required=True, help="output folder (created; must be empty unless --overwrite)")
    rp.add_argument("--overwrite", action="store_true", help="replace a non-empty output folder")
    rp.add_argument("--plot", action="store_true", help="write PNG plots")
    rp.add_argument("--animate", action="store_true", help="write an animation (MP4 with ffmpeg, else GIF)")

    rr = sub.add_parser("reproduce", help="regenerate every result of the paper's Section V")
    rr.add_argument("--out", required=True, help="output folder")
    rr.add_argument("--overwrite", action="store_true")
    rr.add_argument("--jobs", type=int, default=None, help="worker processes (default: up to 2)")
    rr.add_argument("--quick", action="store_true",
                    help="a small smoke version (N = 4, 5; 2 trials; 150 steps) — not the paper's numbers")
    bp = sub.add_parser("bench", help="speed against the routes a user would otherwise take, side by side")
    bp.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    bp.add_argument("--json", default=None, help="also write the raw numbers to this file")
    from .runtime.cli import add_parsers
    from .sweep.cli import add_parser

    add_parser(sub)
    add_parsers(sub)
    return ap


def _bench(args: argparse.Namespace) -> None:
    from .bench import format_report, run_bench

    res = run_bench(quick=args.quick, progress=lambda msg: print(f"bench: {msg} ...", file=sys.stderr, flush=True))
    print(format_report(res))
    if args.json:
        from pathlib import Path

        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")


def _list() -> None:
    from .builtins import BUILTINS
    from .robots import PROFILES

    width = max(len(n) for n in (*BUILTINS, *PROFILES))
    print("scenarios:")
    for name, b in BUILTINS.items():
        n = f"N={b.default_agents}" + ("" if b.fixed_agents else ", --agents")
        print(f"  {name:<{width}}  {b.description} ({n})")
    print("robot profiles (--robot; SI units):")
    for name, p in PROFILES.items():
        limits = ", ".join(f"{k} {getattr(p, k):g}" for k in ("v_max", "omega_max", "a_max", "alpha_max")
                           if getattr(p, k) is not None)
        print(f"  {name:<{width}}  {limits}{', forward only' if p.forward_only else ''}")


def _section(name: str) -> str:
    """Which formulation reads the parameter: "common", or the formulation's name."""
    from .formulations import COMMON_PARAMETERS, FORMULATIONS

    if name in COMMON_PARAMETERS:
        return "common"
    return next(f for f, spec in FORMULATIONS.items() if name in spec.parameters)


def _fmt(value: object) -> str:
    if isinstance(value, float):
        r = value / math.pi
        if abs(r) >= 0.05 and abs(r * 20 - round(r * 20)) < 1e-9:
            return {0.5: "π/2", 1.0: "π"}.get(round(r, 6), f"{r:g}π")
        return f"{value:g}"
    return str(value)


def parameter_table() -> str:
    """The README's parameter table (Markdown), generated from :data:`PARAM_DOCS` and the presets."""
    order = ["common", *[f for f in PRESETS]]
    names = sorted(PARAM_DOCS, key=lambda n: order.index(_section(n)))
    lines = ["| name | symbol | unit | read by | " + " | ".join(f"`{p}`" for p in PRESETS) + " | meaning |",
             "|---" * (5 + len(PRESETS)) + "|"]
    for n in names:
        sym, unit, doc = PARAM_DOCS[n]
        sec = _section(n)
        vals = [_fmt(getattr(p, n)) if sec in ("common", p.formulation) else "–" for p in PRESETS.values()]
        cells = [n, sym, unit, sec, *vals, doc]
        lines.append("| " + " | ".join(c.replace("|", "or") if i == 2 else c.replace("|", "\\|")
                                       for i, c in enumerate(cells)) + " |")
    return "\n".join(lines)


def _params(name: str, markdown: bool) -> None:
    if markdown:
        print(parameter_table())
        return
    p = PRESETS[name]
    for key, (sym, unit, doc) in PARAM_DOCS.items():
        sec = _section(key)
        if sec in ("common", p.formulation):
            print(f"{key:<16} {sym:<6} = {getattr(p, key)!r:<22} [{unit}]  ({sec}) {doc}")


def _run(args: argparse.Namespace) -> None:
    from .runner import output_dir, parse_faults, parse_set, resolve_params, resolve_scenario, run, write_run

    scenario = resolve_scenario(args.scenario, args.agents, args.seed, args.robot)
    params, preset_name = resolve_params(scenario, args.preset, parse_set(args.set))
    from ._numba_cache import announce_compilation
    from .checks import check_run_size

    if args.steps is None or (isinstance(args.steps, int) and args.steps >= 1):  # else run() names the bad value
        check_run_size(scenario.n_agents, scenario.dim, args.steps or scenario.steps, params.sensing_radius)
    cold = announce_compilation()  # after every check that needs no kernel: an error stays one line
    with output_dir(args.out, args.overwrite) as tmp:
        traj = run(scenario, args.method, params, steps=args.steps, solver=args.solver,
                   faults=parse_faults(args.fault))
        if cold:
            print(f"deadlock-cbf: compiled in {traj.warmup_s:.0f} s (metrics.json: warmup_s; wall_time_s excludes it)",
                  file=sys.stderr)
        metrics = write_run(traj, tmp, {"preset": preset_name, "seed": args.seed, "solver": args.solver},
                            plot=args.plot, animate=args.animate)
    keys = ("outcome", "all_reached", "mean_final_distance", "min_separation", "collisions", "deadlocked",
            "fallbacks", "wall_time_s", "warmup_s")
    print(json.dumps({k: metrics[k] for k in keys}))
    print(f"wrote {args.out}")


def _reproduce(args: argparse.Namespace) -> None:
    from tqdm import tqdm

    from .reproduce import count_runs, reproduce
    from .runner import output_dir

    if args.jobs is not None and args.jobs < 1:
        raise DeadlockCBFError(f"--jobs must be a positive number of worker processes. Got {args.jobs}")
    kw = {"ns": (4, 5), "trials": 2, "steps": 150} if args.quick else {}
    total = count_runs(kw.get("ns", range(4, 13)), kw.get("trials", 10), kw.get("steps", 500))  # type: ignore[arg-type]
    from ._numba_cache import announce_compilation

    announce_compilation()  # the workers compile before the first job completes
    with output_dir(args.out, args.overwrite) as tmp, tqdm(total=total, desc="reproduce", unit="run") as bar:
        summary = reproduce(tmp, jobs=args.jobs, progress=bar.update, **kw)  # type: ignore[arg-type]
    for p, res in summary["presets"].items():
        if res["claims"] is None:  # 150-step runs of N = 4, 5 say nothing of claims made at t = 500, N up to 12
            print(f"{p}: quick smoke run (N = 4, 5; 2 trials; 150 steps): the claims are judged by the full run only")
        else:
            held = [k for k, v in res["claims"].items() if v["held"]]
            print(f"{p}: claims reproduced {len(held)}/4: {', '.join(held) or 'none'}")
    print(f"wrote {args.out} (summary.md, summary.json, figures)")


def _one_line_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                      file: object = None, line: str | None = None) -> None:
    print(f"deadlock-cbf: warning: {message}", file=sys.stderr)


def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` was caused by Ctrl-C or SIGTERM: a KeyboardInterrupt raised while compiled code had called
    back into Python (numba unpickling a constant) reaches us wrapped in a SystemError."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    warnings.showwarning = _one_line_warning
    try:
        if args.command == "list":
            _list()
        elif args.command == "params":
            _params(args.preset, args.markdown)
        elif args.command == "run":
            _run(args)
        elif args.command == "reproduce":
            _reproduce(args)
        elif args.command == "bench":
            _bench(args)
        elif args.command == "sweep":
            from .sweep.cli import dispatch as sweep

            sweep(args)
        else:
            from .runtime.cli import dispatch

            dispatch(args)
    except BrokenPipeError:  # e.g. `deadlock-cbf run ... | head`: the reader left; the run itself is complete
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
        return 0
    except DeadlockCBFError as exc:
        print(f"deadlock-cbf: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"deadlock-cbf: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("deadlock-cbf: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - a bug of ours: one line for the user, the traceback with --debug
        if _interrupted(exc) or TERMINATED["terminated"]:
            print("deadlock-cbf: interrupted", file=sys.stderr)
            return 130
        if args.debug:
            raise
        print(f"deadlock-cbf: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback "
              f"and report it)", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
