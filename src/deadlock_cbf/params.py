"""Controller parameters: one frozen, validated structure with the paper's symbols, units and defaults.

Units follow the paper's experiment: lengths in the scenario's unit (the authors use metres x 10), time in
seconds. ``h`` (the pairwise CBF) therefore has units of length², ``D`` (the collinearity measure) length⁴.

Two presets exist:

* ``paper`` — the authors' values (reference.md §2) under the exact semantics of the paper (Eq. 7, 17, 18, 20).
* ``default`` — the library's defaults: the deadlock-free ``roundabout`` formulation (docs/formulation.md), whose
  parameters are scale-free (the same values for metres and for the authors' ×10 units, for any N and radius).

Example:
    >>> from deadlock_cbf.params import Params, preset
    >>> p = preset("paper").replace(q=100.0)
    >>> p.q
    100.0
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .errors import InvalidParameterError

#: the three methods of the paper: plain CLF-CBF, always-on resolution (Reis et al.), the adaptive switch (Eq. 20)
METHODS: tuple[str, ...] = ("clf-cbf", "deadlock-resolution", "adaptive")

__all__ = ["Params", "preset", "PRESETS", "DEFAULT_PRESET", "PARAM_DOCS", "LENGTH_POWER", "scaled_params"]

# name -> (symbol, unit, meaning).  The single source of the parameter documentation (README, CLI help).
PARAM_DOCS: dict[str, tuple[str, str, str]] = {
    "gamma": ("γ", "1/s", "CLF decay rate, γ(V) = γ·V (Eq. 7, 20a)"),
    "alpha": ("α", "1/s", "CBF rate, α(h) = α·h (Eq. 7, 17, 20b)"),
    "beta": ("β", "1/s", "auxiliary CBF rate, β(h_D) = β·h_D (Eq. 20c)"),
    "p": ("p", "1/length² | -", "weight of the CLF slack δ² in the cost (Eq. 7, 20); the paper's δ relaxes V̇ of V = "
          "‖x − g‖² [length²/s], the roundabout's of V/r_i"),
    "q": ("q", "(length/rad)² | -", "weight of the rotation rate ‖ω‖² in the cost (Eq. 20); the roundabout weighs it "
          "by r_i² (scale-free)"),
    "epsilon": ("ε", "length⁴", "collinearity threshold in h_D = ψ(h)(D − ε) (Eq. 15)"),
    "psi_width": ("σ", "length²", "width of ψ(h) = exp(−(h/σ)²) (Eq. 15)"),
    "psi_min": ("ψ_min", "-", "an auxiliary row is dropped where ψ(h) ≤ ψ_min"),
    "phi": ("φ", "length²/s", "risk offset keeping R_i positive (Eq. 17)"),
    "c": ("c", "length²/s | 1/s", "risk at which ζ = ½ (Eq. 18); the roundabout's risk is scale-free [1/s]"),
    "steepness": ("t", "s/length² | s", "steepness of the sigmoid ζ(R) (Eq. 18)"),
    "zeta_min": ("ζ_min", "-", "auxiliary rows are dropped when ζ_i < ζ_min (pitfall 2)"),
    "omega_c": ("ω_c", "rad/s", "rotation rate commanded by the fallback (Remark 3; the roundabout's fallback is "
                "the least-violation command instead)"),
    "theta0": ("θ₀", "rad", "initial rotation angle of Q (2D; about the z axis in 3D)"),
    "rotation_center": ("c_Q", "length", "centre of the rotation in V_q(x, Q) = V(Q(x − c_Q) + c_Q); None = origin"),
    "responsibility": ("W", "-", '"equal": W_i = ½; "risk": W_i = R_j / (R_i + R_j) (Lemma 2)'),
    "sensing_radius": ("r_s", "length", "agents/obstacles whose nearest point is farther are not sensed; None = all"),
    "u_max": ("u_max", "length/s", "input bound ‖u‖∞ ≤ u_max as QP rows; None = unbounded"),
    "margin": ("m", "length", "safety margin on every radius sum: h = ‖x_i − x_j‖² − (r_i + r_j + m)²; "
               "≥ 2b for sensed positions off by at most b"),
    "formulation": ("-", "-", '"paper" (Eq. 7/20 exactly) or "roundabout" (the deadlock-free default)'),
    "theta_max": ("θ_max", "rad", "bound of the rotation angle, 0 ≤ θ ≤ θ_max"),
    "theta_queue": ("θ_q", "rad", "2D, where confined: the bound of the rotation angle of a moving agent that no agent "
                    "ahead comes towards, θ_q + (θ_max − θ_q)·o_i (o_i: how fast they come; docs/formulation.md, "
                    "*wedge escape*); None or any θ_q ≥ θ_max: θ_max everywhere (the rule off)"),
    "omega_max": ("ω_max", "rad/s", "bound of the rotation rate |ω|"),
    "k_theta": ("k_θ", "1/s", "restoring gain, ω_nom = k_θ(ζ θ_max − θ)"),
    "kappa_theta": ("κ_θ", "1/s", "rate of the CBF keeping θ in [0, θ_max] (κ_θ dt ≤ 1)"),
    "risk_tau": ("τ", "s", "time constant of the broadcast-velocity low-pass in the risk"),
    "goal_gate": ("κ_g", "-", "ζ is gated by 1 − exp(−‖x − g‖²/(κ_g r)²)"),
    "wait_gate": ("κ_w", "-", "the waiting signal (give way, yield) is gated by 1 − exp(−‖x − g‖²/(κ_w r)²)"),
    "wait_pace": ("κ_p", "-", "in the open the waiting signal reads progress against νγ max(r, κ_p min(‖x − g‖, "
                  "2u_max/γ)) (its pace), where confined against νγr; 0: everywhere against νγr"),
    "activation_range": ("λ", "-", "adaptive: ζ weighted by max_j exp(−max(h_ij/(r_i+r_j)², 0)/λ) "
                         "(2-D: for an agent that waits)"),
    "speed_factor": ("κ_u", "-", "speed bound ‖u‖∞ ≤ κ_u γ max(‖x − g‖, r) as QP rows"),
    "escape_angle": ("θ_esc", "rad", "a stalled agent may turn its goal up to θ_esc ≥ θ_max"),
    "stall_speed": ("ν", "-", "stalled means broadcast speed ≲ ν·γ·r (stall = exp(−(‖ū‖/(νγr))²))"),
    "alpha_robot": ("α_r", "1/s", "cap on the CBF rate α (Eq. 17, 20b) of an agent with a robot profile (limit rows: "
                    "it must brake within them) and of every row against a moving obstacle (it makes no room)"),
    "detour_after": ("τ_d", "-", "an agent waiting (waiting > ½) for a net τ_d/γ seconds plans its route anew round "
                     "the agents at rest beside it (deadlock_cbf.detour; with route: geodesic, not clf-cbf); 0: never"),
    "route": ("-", "-", '"geodesic": where a static obstacle hides the goal, steer along the shortest path round the '
              'obstacles (deadlock_cbf.routing); "none": straight at the goal (Eq. 7)'),
    "clf_mode": ("-", "-", '"slack": the CLF row with slack δ in the QP (Eq. 20a); "track": the optimum of the CLF '
                 'row alone is a nominal command the barrier rows filter — smooth, slower in crowds'),
}

#: the power of length in the unit of each parameter that has one, as (roundabout, paper) — they differ where the
#: roundabout divides by the radius (V/r_i, q r_i², the risk over (r_i + r_j)²), which :data:`PARAM_DOCS` writes
#: as units "paper | roundabout"; :func:`scaled_params` multiplies a value by factor**power
LENGTH_POWER: dict[str, tuple[int, int]] = {
    "sensing_radius": (1, 1), "u_max": (1, 1), "margin": (1, 1), "rotation_center": (1, 1),
    "epsilon": (4, 4), "psi_width": (2, 2), "phi": (2, 2),
    "p": (0, -2), "q": (0, 2), "c": (0, 2), "steepness": (0, -2),
}


def scaled_params(params: Mapping[str, Any], factor: float, formulation: str) -> dict[str, Any]:
    """``params`` (parameter overrides, by name) for lengths × ``factor``: each value with a length in its unit
    multiplied by factor**power (:data:`LENGTH_POWER`, by ``formulation``); None stays None, the rest is unchanged.
    The same controller then makes the same motion × factor (scale-invariance tests)."""
    if formulation not in ("roundabout", "paper"):
        raise InvalidParameterError(f"formulation must be 'roundabout' or 'paper'. Got {formulation!r}")
    out = dict(params)
    for name, powers in LENGTH_POWER.items():
        value = out.get(name)
        if value is None:
            continue
        power = powers[formulation == "paper"]
        if power:
            out[name] = [float(v) * factor ** power for v in value] if name == "rotation_center" else \
                value * factor ** power
    return out


_POSITIVE = ("gamma", "alpha", "beta", "p", "q", "psi_width", "steepness", "theta_max", "theta_queue", "omega_max",
             "k_theta", "kappa_theta", "risk_tau", "goal_gate", "wait_gate", "escape_angle", "stall_speed",
             "activation_range", "speed_factor", "alpha_robot")
_NONNEGATIVE = ("epsilon", "phi", "margin", "wait_pace", "detour_after")
_UNIT_INTERVAL = ("psi_min", "zeta_min")
_RESPONSIBILITIES = ("equal", "risk")
_CLF_MODES = ("slack", "track")
_ROUTES = ("none", "geodesic")
_CHOICES = {"responsibility": _RESPONSIBILITIES, "clf_mode": _CLF_MODES, "route": _ROUTES}


@dataclass(frozen=True)
class Params:
    """Parameters of the three controllers (see :data:`PARAM_DOCS` for symbols and units).

    Construct with keywords, from a mapping with :meth:`from_mapping`, or from a preset with :func:`preset`.
    Every field is validated on construction; a bad value raises :class:`InvalidParameterError` naming it.
    """

    gamma: float = 1.0
    alpha: float = 3.0
    beta: float = 1.0
    p: float = 4.0
    q: float = 2.5
    epsilon: float = 0.1
    psi_width: float = 1.0
    psi_min: float = 1e-12
    phi: float = 0.0
    c: float = -1.0
    steepness: float = 4.0
    zeta_min: float = 1e-3
    omega_c: float = 0.1
    theta0: float = 0.0
    rotation_center: tuple[float, ...] | None = None
    responsibility: str = "equal"
    sensing_radius: float | None = None
    u_max: float | None = None
    margin: float = 0.0
    formulation: str = "roundabout"
    theta_max: float = math.pi / 2
    theta_queue: float | None = math.pi / 3  # was None (off; opt-in in session 31): docs/liveness.md, session 32
    omega_max: float = 2.0
    k_theta: float = 4.0
    kappa_theta: float = 10.0
    risk_tau: float = 0.5
    goal_gate: float = 1.4  # was 2 (and read by the waiting signal too): docs/formulation.md "Defaults and tuning rule"
    wait_gate: float = 2.0
    wait_pace: float = 1.0  # new in this version (0 before): docs/liveness.md, "the creep at the stall speed"
    activation_range: float = 3.0
    speed_factor: float = 1.0
    escape_angle: float = 0.9 * math.pi
    stall_speed: float = 0.2  # was 0.1: docs/formulation.md "Defaults and tuning rule"
    alpha_robot: float = 1.0
    clf_mode: str = "slack"
    route: str = "geodesic"
    detour_after: float = 10.0  # new in this version: docs/liveness.md, "Detours"

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name.startswith("_"):
                continue
            value = getattr(self, f.name)
            if f.name in ("responsibility", "formulation", "clf_mode", "route"):
                choices = _CHOICES.get(f.name) or tuple(_formulations())
                if value not in choices:
                    raise InvalidParameterError(f"{f.name} must be one of {choices}. Got: {value!r}")
                continue
            if f.name == "rotation_center":
                if value is not None:
                    object.__setattr__(self, f.name, _as_center(value))
                continue
            if f.name in ("sensing_radius", "u_max", "theta_queue") and value is None:
                continue
            value = _as_float(f.name, value)
            object.__setattr__(self, f.name, value)
            if f.name in _POSITIVE or f.name in ("sensing_radius", "u_max"):
                if not value > 0:
                    raise InvalidParameterError(f"{f.name} must be > 0. Got: {f.name}={value!r}")
            elif f.name in _NONNEGATIVE:
                if value < 0:
                    raise InvalidParameterError(f"{f.name} must be >= 0. Got: {f.name}={value!r}")
            elif f.name in _UNIT_INTERVAL and not 0 <= value < 1:
                raise InvalidParameterError(f"{f.name} must be in [0, 1). Got: {f.name}={value!r}")

        if not self.theta_max <= self.escape_angle <= math.pi:
            raise InvalidParameterError(
                f"escape_angle must lie in [theta_max, pi]. Got: escape_angle={self.escape_angle!r}, "
                f"theta_max={self.theta_max!r}"
            )
        from .formulations import foreign_parameters

        foreign = foreign_parameters(self, _formulations())
        if foreign:
            raise InvalidParameterError(
                f"{', '.join(f'{n}={getattr(self, n)!r}' for n in foreign)}: not a parameter of the "
                f"{self.formulation!r} formulation, which would ignore it; remove it or choose the formulation "
                f"that reads it (deadlock-cbf params lists each formulation's parameters)")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The public parameter names, in declaration order."""
        return tuple(f.name for f in fields(cls) if not f.name.startswith("_"))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], base: Params | None = None) -> Params:
        """Build parameters from ``values`` on top of ``base`` (default: the library defaults).

        Raises:
            InvalidParameterError: for an unknown name (the name and the valid ones are listed) or a bad value.
        """
        base = base if base is not None else cls()
        unknown = sorted(set(values) - set(cls.names()))
        if unknown:
            raise InvalidParameterError(
                f"unknown parameter name(s) {unknown}; valid names are: {', '.join(cls.names())}"
            )
        return dataclasses.replace(base, **dict(values))

    def replace(self, **changes: Any) -> Params:
        """A copy with ``changes`` applied (validated; unknown names are an error)."""
        return Params.from_mapping(changes, base=self)

    def to_dict(self) -> dict[str, Any]:
        """Every parameter as a JSON-serialisable dict (``rotation_center`` as a list or None)."""
        out: dict[str, Any] = {}
        for name in self.names():
            value = getattr(self, name)
            out[name] = list(value) if isinstance(value, tuple) else value
        return out


def _formulations() -> dict:
    from .formulations import FORMULATIONS  # late: the formulations read Params

    return FORMULATIONS


def _as_float(name: str, value: Any) -> float:
    if isinstance(value, (bool, str)) or not isinstance(value, (int, float, np.integer, np.floating)):
        hint = " (a string; in YAML write a number such as 1.5 or 1.0e-3)" if isinstance(value, str) else ""
        raise InvalidParameterError(f"{name} must be a real number. Got: {name}={value!r}{hint}")
    value = float(value)
    if not math.isfinite(value):
        raise InvalidParameterError(f"{name} must be finite. Got: {name}={value!r}")
    if abs(value) > 1e12:
        raise InvalidParameterError(f"{name} = {value!r} is beyond ±1e12, where the QP loses all precision; rescale")
    return value


def _as_center(value: Any) -> tuple[float, ...]:
    try:
        center = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"rotation_center must be None or a list of coordinates. Got: rotation_center={value!r}"
        ) from None
    if len(center) < 2 or not all(math.isfinite(v) for v in center):
        raise InvalidParameterError(
            f"rotation_center must have at least 2 finite coordinates. Got: rotation_center={value!r}"
        )
    return center


def _paper() -> Params:
    """The authors' values (reference.md §2): units metres x 10, r = 2, dt = 0.05 s."""
    return Params(
        gamma=1.0, alpha=1.0, beta=1.0, p=1.0, q=10.0, epsilon=0.1, psi_width=1.0, psi_min=1e-12,
        phi=2000.0, c=1960.0, steepness=10.0, zeta_min=1e-3, omega_c=0.1, theta0=math.pi / 2,
        rotation_center=None, responsibility="equal", sensing_radius=None, u_max=None, formulation="paper",
        route="none",
    )


class _Presets(Mapping[str, Params]):
    """The presets, each built on first use: building a Params validates it against the formulations, whose
    modules hold compiled kernels — a command line that only prints its help must not import them."""

    _make = {"paper": _paper, "roundabout": Params}

    def __init__(self) -> None:
        self._built: dict[str, Params] = {}

    def __getitem__(self, name: str) -> Params:
        if name not in self._built:
            self._built[name] = self._make[name]()
        return self._built[name]

    def __iter__(self) -> Any:
        return iter(self._make)

    def __len__(self) -> int:
        return len(self._make)


#: presets by the formulation they select; the library's default is :data:`DEFAULT_PRESET`
PRESETS: Mapping[str, Params] = _Presets()
DEFAULT_PRESET = "roundabout"


def preset(name: str) -> Params:
    """The named parameter preset: ``"paper"`` (the paper as written) or ``"roundabout"`` (the default)."""
    try:
        if not isinstance(name, str):
            raise KeyError(name)
        return PRESETS[name]
    except KeyError:
        raise InvalidParameterError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}") from None
