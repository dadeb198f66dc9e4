"""The runtime's commands: ``agent`` (one robot's process), ``fleet-sim`` (simulated robots), ``fleet`` (both)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from ..errors import DeadlockCBFError

__all__ = ["add_parsers", "dispatch", "COMMANDS"]

COMMANDS = ("agent", "fleet-sim", "fleet", "fleet-report")


def add_parsers(sub: Any) -> None:
    hub = {"default": None, "help": "Zenoh endpoint of the hub, overriding the fleet file's transport.hub"}
    ag = sub.add_parser("agent", help="one robot's process: its controller over Zenoh at the fleet's rate")
    ag.add_argument("--fleet", required=True, help="fleet file (a scenario with robot names and a fleet: section)")
    ag.add_argument("--id", required=True, help="this robot's name in the fleet file")
    ag.add_argument("--hub", **hub)
    ag.add_argument("--duration", type=float, default=None, help="seconds to run (default: until SIGTERM, at most "
                                                                 "the fleet's duration + 60 s)")
    ag.add_argument("--out", default=None, help="folder for this robot's report (agent-NAME.json)")
    ag.add_argument("--bag", default=None, help="rosbag2 (MCAP) folder to write of what it received and sent")
    ag.add_argument("--rclpy", action="store_true", help="own pose and cmd_vel through a sourced ROS 2 install "
                                                         "(rclpy); broadcasts stay on Zenoh")
    fs = sub.add_parser("fleet-sim", help="simulated robots (the simulator's dynamics) as a Zenoh peer")
    fs.add_argument("--fleet", required=True)
    fs.add_argument("--hub", **hub)
    fs.add_argument("--wait", type=float, default=30.0,
                    help="seconds to wait for every robot process to come up (default 30), and past that for those "
                         "still starting (compiling their kernels), at most 600 s more")
    fs.add_argument("--out", default=None, help="folder for the report (fleet-sim.json)")
    fs.add_argument("--bag", default=None, help="rosbag2 (MCAP) folder to write of the true poses")
    fl = sub.add_parser("fleet", help="start fleet-sim and one agent process per robot, stop them all at the end")
    fl.add_argument("--fleet", required=True)
    fl.add_argument("--hub", **hub)
    fl.add_argument("--out", required=True, help="output folder (created; must be empty unless --overwrite)")
    fl.add_argument("--overwrite", action="store_true", help="replace a previous output of the tool")
    fl.add_argument("--local", action="store_true",
                    help="no middleware: every robot's node in this process, in lockstep with the simulated robots")
    fr = sub.add_parser("fleet-report", help="a fleet run's bags into metrics.json, trajectory.npz and plots")
    fr.add_argument("run", help="the output folder of 'deadlock-cbf fleet' (with fleet.yaml and bags/)")
    fr.add_argument("--out", required=True, help="output folder (created; must be empty unless --overwrite)")
    fr.add_argument("--overwrite", action="store_true", help="replace a previous output of the tool")
    fr.add_argument("--plot", action="store_true", help="write PNG plots")


def _fleet(args: argparse.Namespace) -> Any:
    from .fleet import load_fleet

    fleet = load_fleet(args.fleet)
    if args.hub:
        if "/" not in args.hub:
            raise DeadlockCBFError(f"--hub must be a Zenoh endpoint such as tcp/127.0.0.1:7450. Got {args.hub!r}")
        fleet = dataclasses.replace(fleet, transport=dataclasses.replace(fleet.transport, hub=args.hub))
    return fleet


def _require_runtime() -> None:
    try:
        import rosbags  # noqa: F401
        import zenoh  # noqa: F401
    except ImportError as exc:
        raise DeadlockCBFError(f"the runtime needs eclipse-zenoh and rosbags ({exc.name} is missing): "
                               "pip install 'deadlock-cbf[runtime]'") from None


def dispatch(args: argparse.Namespace) -> None:
    _require_runtime()
    if args.command == "fleet-report":
        return _report(args)
    fleet = _fleet(args)
    out = None if getattr(args, "out", None) is None else Path(args.out)
    if args.command in ("agent", "fleet-sim"):  # they add files to a folder: never over someone else's
        written = f"agent-{args.id}.json" if args.command == "agent" else "fleet-sim.json"
        for path in ([out / written] if out is not None else []) + ([Path(args.bag)] if args.bag else []):
            if path.exists():
                raise DeadlockCBFError(f"{str(path)!r} exists; give another --out or --bag (nothing is overwritten)")
    if args.command == "agent":
        from .zenoh_backend import run_agent

        fleet.index(args.id)  # a clear error before any network
        if args.rclpy:
            try:
                import rclpy  # noqa: F401
            except ImportError:
                raise DeadlockCBFError("--rclpy needs a sourced ROS 2 install (rclpy not found); without it the "
                                       "agent speaks rmw_zenoh directly: set fleet.transport.ros2_domain") from None
        report = run_agent(fleet, args.id, out, args.duration, None if args.bag is None else Path(args.bag),
                           rclpy=args.rclpy)
        print(json.dumps(report.summary()))
    elif args.command == "fleet-sim":
        from .zenoh_backend import run_fleet_sim

        print(json.dumps(run_fleet_sim(fleet, out, wait_s=args.wait, bag=None if args.bag is None else Path(args.bag))))
    else:
        from ..runner import output_dir

        with output_dir(args.out, args.overwrite) as tmp:
            if args.local:
                from .sim import run_local

                res: dict = {"sim": run_local(fleet).summary()}
                (tmp / "fleet.json").write_text(json.dumps(res, indent=2) + "\n")
            else:
                from .launch import launch

                res = launch(fleet, Path(args.fleet), tmp)
        sim = res["sim"] or {}
        print(json.dumps({k: sim.get(k) for k in ("all_home", "collisions", "min_separation_m", "reached_s",
                                                   "dead")}))
        print(f"wrote {args.out}")


def _report(args: argparse.Namespace) -> None:
    from ..runner import output_dir, write_run
    from .bags import trajectory_from_bags
    from .fleet import load_fleet

    run = Path(args.run)
    if not (run / "fleet.yaml").is_file() or not (run / "bags").is_dir():
        raise DeadlockCBFError(f"{str(run)!r} is not the output of 'deadlock-cbf fleet' (no fleet.yaml and bags/)")
    fleet = load_fleet(run / "fleet.yaml")
    traj, unread = trajectory_from_bags(fleet, run / "bags")
    with output_dir(args.out, args.overwrite) as tmp:
        metrics = write_run(traj, tmp, {"source": "fleet bags", "unreadable_bags": unread}, plot=args.plot)
    keys = ("all_reached", "min_separation", "collisions", "fallbacks")
    print(json.dumps({**{k: metrics.get(k) for k in keys}, "unreadable_bags": unread}))
    print(f"wrote {args.out}")
