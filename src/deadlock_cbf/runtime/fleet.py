"""Fleet files: the robots of one deployment, their controller, the rate, the transport and the simulated faults.

A fleet file is a scenario file (:mod:`deadlock_cbf.scenarios`: agents with start, goal, radius, heading, robot
profile; obstacles; dynamics; ``preset``/``params``; ``length_unit`` [m]) whose agents have a ``name`` and which has
a ``fleet:`` section — so ``deadlock-cbf run fleet.yaml --method adaptive`` simulates the very fleet the
``agent`` processes drive::

    dynamics: unicycle
    projection_distance: 0.5
    length_unit: 0.1            # lengths in decimetres; the wire is in metres
    robot: rosbot2-pro
    agents:
      - {name: r0, start: [0, 0], goal: [40, 0], radius: 2}
      - {name: r1, start: [40, 0], goal: [0, 0], radius: 2}
    fleet:
      method: adaptive
      rate_hz: 20               # control rate (the scenario's dt is 1 / rate_hz)
      stale_after: 5            # cycles: a silent neighbour becomes a static obstacle (node.NeighbourTable)
      forget_after: null        # cycles: then it is forgotten (null, the default: never — it may still be there)
      duration_s: 30            # how long a fleet runs unless every robot arrives first
      transport: {hub: "tcp/127.0.0.1:7450", ros2_domain: null, cmd_vel: Twist}
      sim: {pose_noise: 0.0, delay_s: 0.0, loss: 0.0, die: {r1: 8.0}, stall: 0.0, rate_hz: 100}

The dropout policy needs every robot to stop within ``stale_after`` periods of its last command (a motor driver's
command watchdog, e.g. ``diff_drive_controller``'s ``cmd_vel_timeout``): a neighbour silent for that long is taken
for one that has stopped.  ``fleet-sim``'s robots stop after ``sim.command_timeout_s`` (default and largest
``stale_after / rate_hz``).

Transport (:mod:`deadlock_cbf.runtime.zenoh_backend`): Zenoh peers with multicast scouting off; the simulator (or
a Zenoh router such as ROS 2's ``rmw_zenohd``) listens on ``hub``, every robot process connects to it and listens
on ``listen`` (default ``tcp/127.0.0.1:0``: loopback, a free port) — never on every interface unless the file
says so.  ``ros2_domain``: use ``rmw_zenoh``'s keys and attachments in that ROS 2 domain (:mod:`.wire`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from ..params import METHODS
from ..scenario_file import from_mapping, read_yaml
from ..scenarios import Scenario

__all__ = ["Fleet", "SimFaults", "Transport", "fleet_from_mapping", "load_fleet"]

_FLEET_KEYS = {"method", "rate_hz", "stale_after", "forget_after", "duration_s", "transport", "sim"}
_TRANSPORT_KEYS = {"hub", "listen", "multicast", "ros2_domain", "cmd_vel", "lease_ms"}
_SIM_KEYS = {"pose_noise", "delay_s", "loss", "die", "stall", "command_timeout_s", "rate_hz", "seed"}
CMD_TYPES = ("Twist", "TwistStamped")


@dataclass(frozen=True)
class Transport:
    """Where the processes meet (Zenoh endpoints) and which keys they use."""

    hub: str = "tcp/127.0.0.1:7450"  #: the endpoint the simulator (or a router) listens on; robots connect to it
    listen: str = "tcp/127.0.0.1:0"  #: where each robot process listens (loopback, a free port)
    multicast: bool = False  #: multicast scouting (off: peers meet through ``hub`` and gossip)
    ros2_domain: int | None = None  #: rmw_zenoh's keys and attachments in this ROS 2 domain; None: plain keys
    cmd_vel: str = "Twist"  #: the command's type: Twist or TwistStamped
    lease_ms: int = 1000  #: Zenoh's session lease: a hung peer's liveliness token goes after about this long


@dataclass(frozen=True)
class SimFaults:
    """The faults a simulated fleet goes through (``fleet-sim``'s robots and the robots' processes)."""

    pose_noise: float = 0.0  #: bound of the uniform error on each published position [m]
    delay_s: float = 0.0  #: delay of each published pose [s]
    loss: float = 0.0  #: probability that a published pose is lost
    die: Mapping[str, float] = field(default_factory=dict)  #: robot name -> time [s] it dies (stops, goes silent)
    #: probability that a robot's process skips a control cycle (starved of CPU; its robot holds its last command)
    stall: float = 0.0
    #: a robot with no command for this long stops (its driver's watchdog) [s]; a fleet file's default is
    #: :attr:`Fleet.window_s` (0.25 s at the default 5 cycles, 20 Hz)
    command_timeout_s: float = 0.25
    rate_hz: float = 100.0  #: integration and pose publication rate
    seed: int = 0


@dataclass(frozen=True)
class Fleet:
    """A validated fleet file: the scenario, the robots' names and the runtime's settings."""

    scenario: Scenario
    names: tuple[str, ...]
    method: str = "adaptive"
    rate_hz: float = 20.0
    stale_after: int = 5
    forget_after: int | None = None  #: None: a silent robot stays an obstacle until it is heard again
    duration_s: float = 60.0
    transport: Transport = field(default_factory=Transport)
    sim: SimFaults = field(default_factory=SimFaults)
    source: str = "fleet"

    def index(self, name: str) -> int:
        """The agent index of robot ``name`` (a clear error naming the robots if there is none)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ScenarioError(f"{self.source}: no robot named {name!r}; the fleet has {list(self.names)}") from None

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def window_s(self) -> float:
        """The staleness window ``stale_after / rate_hz`` [s]: a robot silent (or a pose) older than this is taken
        for a stopped one (not acted on); every robot's watchdog must stop it within it."""
        return self.stale_after / self.rate_hz


def load_fleet(path: str | Path) -> Fleet:
    """Read and validate a fleet file (UTF-8 YAML, no repeated keys)."""
    return fleet_from_mapping(read_yaml(path, "fleet"), source=str(path))


def _number(where: str, value: Any, low: float, high: float = float("inf"), integer: bool = False) -> Any:
    kind = int if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kind) or not low <= value <= high:
        want = "an integer" if integer else "a number"
        raise ScenarioError(f"{where} must be {want} in [{low:g}, {high:g}]. Got: {value!r}")
    return value


def _section(where: str, data: Any, allowed: set[str]) -> Mapping[str, Any]:
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{where} must be a mapping. Got: {data!r}")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return data


def _endpoint(where: str, value: Any) -> str:
    if not isinstance(value, str) or "/" not in value:
        raise ScenarioError(f"{where} must be a Zenoh endpoint such as 'tcp/127.0.0.1:7450'. Got: {value!r}")
    return value


def fleet_from_mapping(data: Any, source: str = "fleet") -> Fleet:
    """A :class:`Fleet` from a parsed fleet file; every bad key or value is named with where it is."""
    if not isinstance(data, Mapping) or "fleet" not in data:
        raise ScenarioError(f"{source}: a fleet file is a scenario with a 'fleet:' section (see deadlock_cbf.runtime)")
    f = _section(f"{source}: fleet", data["fleet"], _FLEET_KEYS)
    rate = float(_number(f"{source}: fleet.rate_hz", f.get("rate_hz", 20.0), 1.0, 1000.0))
    if "dt" in data and abs(float(data["dt"]) * rate - 1.0) > 1e-9:
        raise ScenarioError(f"{source}: dt = {data['dt']} differs from 1 / fleet.rate_hz = {1.0 / rate:g}; drop dt")
    scenario = from_mapping({**{k: v for k, v in data.items() if k != "fleet"}, "dt": 1.0 / rate}, source=source)
    names: tuple[str, ...] = ()
    for i, a in enumerate(data["agents"]):
        name = a.get("name") if isinstance(a, Mapping) else None
        if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
            raise ScenarioError(f"{source}: agents[{i}].name must be a non-empty name of letters, digits, _ and -. "
                                f"Got: {name!r}")
        names += (name,)
    if scenario.dim != 2:
        raise ScenarioError(f"{source}: the runtime drives planar robots (d = 2). Got d = {scenario.dim}")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ScenarioError(f"{source}: robot names must be unique; {twice} appear twice")
    method = f.get("method", "adaptive")
    if method not in METHODS:
        raise ScenarioError(f"{source}: fleet.method must be one of {list(METHODS)}. Got: {method!r}")
    t = _section(f"{source}: fleet.transport", f.get("transport"), _TRANSPORT_KEYS)
    domain = t.get("ros2_domain")
    if domain is not None:
        _number(f"{source}: fleet.transport.ros2_domain", domain, 0, 232, integer=True)
    if t.get("cmd_vel", "Twist") not in CMD_TYPES:
        raise ScenarioError(f"{source}: fleet.transport.cmd_vel must be one of {CMD_TYPES}. Got: {t['cmd_vel']!r}")
    transport = Transport(hub=_endpoint(f"{source}: fleet.transport.hub", t.get("hub", Transport.hub)),
                          listen=_endpoint(f"{source}: fleet.transport.listen", t.get("listen", Transport.listen)),
                          multicast=bool(t.get("multicast", False)), ros2_domain=domain,
                          cmd_vel=t.get("cmd_vel", "Twist"),
                          lease_ms=_number(f"{source}: fleet.transport.lease_ms", t.get("lease_ms", 1000), 100,
                                           60_000, integer=True))
    stale = _number(f"{source}: fleet.stale_after", f.get("stale_after", 5), 1, 10_000, integer=True)
    forget = f.get("forget_after")
    if forget is not None:
        forget = _number(f"{source}: fleet.forget_after", forget, stale, 1_000_000, integer=True)
    s = _section(f"{source}: fleet.sim", f.get("sim"), _SIM_KEYS)
    die = _section(f"{source}: fleet.sim.die", s.get("die"), set(names))
    window = stale / rate  # Fleet.window_s: a robot silent this long is taken for stopped; its watchdog stops it
    timeout = float(_number(f"{source}: fleet.sim.command_timeout_s", s.get("command_timeout_s", window), 1e-3))
    if timeout > window + 1e-12:
        raise ScenarioError(f"{source}: fleet.sim.command_timeout_s = {timeout:g} s exceeds stale_after / rate_hz = "
                            f"{window:g} s: its robots would keep moving after their neighbours take them for "
                            f"stopped ones; lower it or raise fleet.stale_after")
    delay = float(_number(f"{source}: fleet.sim.delay_s", s.get("delay_s", 0.0), 0.0, 10.0))
    if delay >= window:
        raise ScenarioError(f"{source}: fleet.sim.delay_s = {delay:g} s is not below stale_after / rate_hz = "
                            f"{window:g} s: every pose would arrive too old to act on; lower it or raise "
                            f"fleet.stale_after")
    sim = SimFaults(pose_noise=float(_number(f"{source}: fleet.sim.pose_noise", s.get("pose_noise", 0.0), 0.0)),
                    delay_s=delay,
                    loss=float(_number(f"{source}: fleet.sim.loss", s.get("loss", 0.0), 0.0, 0.99)),
                    die={n: float(_number(f"{source}: fleet.sim.die.{n}", v, 0.0)) for n, v in die.items()},
                    stall=float(_number(f"{source}: fleet.sim.stall", s.get("stall", 0.0), 0.0, 0.99)),
                    command_timeout_s=timeout,
                    rate_hz=float(_number(f"{source}: fleet.sim.rate_hz", s.get("rate_hz", 100.0), rate, 10_000.0)),
                    seed=_number(f"{source}: fleet.sim.seed", s.get("seed", 0), 0, 2**32 - 1, integer=True))
    return Fleet(scenario=scenario, names=names, method=method, rate_hz=rate, stale_after=stale, forget_after=forget,
                 duration_s=float(_number(f"{source}: fleet.duration_s", f.get("duration_s", 60.0), 0.1, 86_400.0)),
                 transport=transport, sim=sim, source=source)
