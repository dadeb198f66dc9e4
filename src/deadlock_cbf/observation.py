"""What one agent knows when it computes its command: its own state and what it senses of the others.

:class:`Observation` is one robot's local observation (the deployment view).  :class:`ObservationBatch` holds the
observations of N agents, agent axis first, with the sensed others padded to a common K and a mask — the
simulator's view.  Both feed the same controller code (:class:`deadlock_cbf.controller.Controller`).

Neighbours (other agents) and static obstacles share the padded "others" axis; ``other_static`` marks obstacles,
which have zero velocity, take the whole responsibility (W = 1) and no broadcast risk.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from . import _numba_cache  # noqa: F401 - before any compiled function: the cache's locators
from .arrays import (
    MAX_MAGNITUDE,
    all_finite,
    all_positive,
    as_array,
    check_finite,
    check_radius,
    check_unit,
    is_empty,
    is_rotation,
)
from .errors import InvalidInputError
from .kernel import ObsArrays
from .rotation import rot2

__all__ = ["Observation", "ObservationBatch", "check_finite", "as_array"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Observation:
    """One agent's local observation.

    Attributes:
        x: own position (d,) [length].
        goal: own goal (d,) [length].
        radius: own safety radius r_i > 0 [length].
        Q: own rotation (d, d), or in 2D an angle θ [rad].
        u_last: own last applied velocity (d,) [length/s] (zero before the first step).
        neighbor_x: sensed neighbours' positions (K, d).
        neighbor_radius: their radii (K,).
        neighbor_u: their last applied velocities (K, d); zero if not broadcast.
        neighbor_risk: their broadcast risk R_j (K,), needed for ``responsibility="risk"``.
        neighbor_waiting: their broadcast ``waiting`` ∈ [0, 1] (K,) (how little progress each makes towards its goal;
            the default formulation gives way to it); zero if not broadcast.
        obstacle_x: sensed static obstacles' centres (M, d).
        obstacle_radius: their radii (M,).
        obstacle_u: their velocities (M, d) [length/s]; zero (static) if not given.  A moving obstacle — a
            person, a robot that does not cooperate — gets the whole responsibility (W = 1) with its velocity in
            the CBF row: −∇hᵀu ≤ α h − ∇hᵀu_j.
        limit_A, limit_b: the robot's limit rows limit_A u ≤ limit_b, (L, d) and (L,) — its speed, turn-rate and
            acceleration limits this cycle (:func:`deadlock_cbf.limits.limit_rows`); none if not given.
    """

    x: Array
    goal: Array
    radius: float
    Q: Array | float
    u_last: Array | None = None
    neighbor_x: Array | None = None
    neighbor_radius: Array | None = None
    neighbor_u: Array | None = None
    neighbor_risk: Array | None = None
    neighbor_waiting: Array | None = None
    obstacle_x: Array | None = None
    obstacle_radius: Array | None = None
    obstacle_u: Array | None = None
    limit_A: Array | None = None
    limit_b: Array | None = None

    def __post_init__(self) -> None:
        if not _fast_path(self):
            self._validate()

    def _validate(self) -> None:
        """Convert and check every field, naming the first bad one (the path for any input :func:`_fast_path`
        does not take)."""
        x = as_array("x", self.x, (None,))
        d = x.shape[0]
        if d not in (2, 3):
            raise InvalidInputError(f"x must have 2 or 3 coordinates (planar or spatial agents). Got shape {x.shape}")
        set_ = object.__setattr__
        set_(self, "x", x)
        set_(self, "goal", as_array("goal", self.goal, (d,)))
        r = as_array("radius", self.radius, ())
        check_radius("radius", r.reshape(1))
        set_(self, "radius", float(r))
        try:
            Q = np.asarray(self.Q, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError(f"Q must be a rotation matrix ({d}×{d}) or, in 2D, an angle [rad]. "
                                    f"Got: Q={self.Q!r}") from None
        if Q.ndim == 0 and d == 2:
            Q = rot2(float(Q))
        Q = as_array("Q", Q, (d, d))
        if not is_rotation(Q):
            raise InvalidInputError(f"Q must be a rotation (QᵀQ = I, det Q = 1); in 2D pass the angle θ instead. "
                                    f"Got Q = {Q.tolist()}")
        set_(self, "Q", Q)
        set_(self, "u_last", np.zeros(d) if self.u_last is None else as_array("u_last", self.u_last, (d,)))
        nx = np.zeros((0, d)) if is_empty(self.neighbor_x) else as_array("neighbor_x", self.neighbor_x, (None, d))  # type: ignore[arg-type]
        k = nx.shape[0]
        set_(self, "neighbor_x", nx)
        nr = as_array("neighbor_radius", [] if self.neighbor_radius is None else self.neighbor_radius, (k,))
        check_radius("neighbor_radius", nr)
        set_(self, "neighbor_radius", nr)
        nu = np.zeros((k, d)) if self.neighbor_u is None else as_array("neighbor_u", self.neighbor_u, (k, d))
        set_(self, "neighbor_u", nu)
        if self.neighbor_risk is not None:
            set_(self, "neighbor_risk", as_array("neighbor_risk", self.neighbor_risk, (k,)))
        if self.neighbor_waiting is not None:
            set_(self, "neighbor_waiting", check_unit("neighbor_waiting", as_array("neighbor_waiting",
                                                                               self.neighbor_waiting, (k,))))
        ox = np.zeros((0, d)) if is_empty(self.obstacle_x) else as_array("obstacle_x", self.obstacle_x, (None, d))  # type: ignore[arg-type]
        set_(self, "obstacle_x", ox)
        orad = as_array("obstacle_radius", [] if self.obstacle_radius is None else self.obstacle_radius,
                        (ox.shape[0],))
        check_radius("obstacle_radius", orad)
        set_(self, "obstacle_radius", orad)
        set_(self, "obstacle_u", np.zeros((ox.shape[0], d)) if self.obstacle_u is None
             else as_array("obstacle_u", self.obstacle_u, (ox.shape[0], d)))
        if (self.limit_A is None) != (self.limit_b is None):
            raise InvalidInputError("give limit_A and limit_b together (rows limit_A u <= limit_b) or neither")
        la = np.zeros((0, d)) if is_empty(self.limit_A) else as_array("limit_A", self.limit_A, (None, d))  # type: ignore[arg-type]
        set_(self, "limit_A", la)
        set_(self, "limit_b", as_array("limit_b", [] if self.limit_b is None else self.limit_b, (la.shape[0],)))


def _plain(v: object, ndim: int) -> bool:
    """An array the kernels can read as it is: float64, ``ndim``-dimensional, C-contiguous, aligned, writeable."""
    return (type(v) is np.ndarray and v.dtype is _F64 and v.ndim == ndim
            and v.flags.carray)  # C-contiguous, aligned and writeable


_F64 = np.dtype(np.float64)  # native float64: one instance, compared by identity (an equality test costs more)


#: zero-size arrays by dimension: "nothing sensed" (no element to write, so one instance can serve every observation)
_NONE = {d: (np.zeros((0, d)), np.zeros(0)) for d in (2, 3)}


def _fast_path(o: Observation) -> bool:
    """Accept ``o`` at once when every given field is already a plain float array of the right shape and one
    compiled pass finds every value finite, every radius positive and Q a rotation — the robot loop's case, where
    the per-field checks of :meth:`Observation._validate` would cost more than the command.  Anything else (lists,
    other dtypes, a bad value): False, and the slow path converts the fields or names the bad one."""
    x, goal, Q, nx, nr = o.x, o.goal, o.Q, o.neighbor_x, o.neighbor_radius
    if not (_plain(x, 1) and _plain(goal, 1) and _plain(Q, 2) and _plain(nx, 2) and _plain(nr, 1)):
        return False
    d = x.shape[0]
    k = nx.shape[0]  # type: ignore[union-attr]
    if d not in (2, 3) or goal.shape[0] != d or Q.shape != (d, d) or nx.shape[1] != d or nr.shape[0] != k:  # type: ignore[union-attr]
        return False
    r = o.radius
    if not isinstance(r, float):  # a Python or NumPy float
        return False
    zeros = np.zeros
    u_last = zeros(d) if o.u_last is None else o.u_last
    nu = zeros((k, d)) if o.neighbor_u is None else o.neighbor_u
    if not (_plain(u_last, 1) and u_last.shape[0] == d and _plain(nu, 2) and nu.shape == (k, d)):
        return False
    nw, nrisk = o.neighbor_waiting, o.neighbor_risk  # the broadcasts a robot loop passes every cycle
    if nw is not None and not (_plain(nw, 1) and nw.shape[0] == k and _all_unit(nw)):
        return False
    if nrisk is not None and not (_plain(nrisk, 1) and nrisk.shape[0] == k and all_finite(nrisk)):
        return False
    if o.obstacle_x is not None or o.obstacle_radius is not None or \
            o.obstacle_u is not None or o.limit_A is not None or o.limit_b is not None:
        return False
    if not _all_valid(x, goal, r, Q, u_last, nx, nr, nu):
        return False
    set_ = object.__setattr__
    set_(o, "radius", float(r))
    set_(o, "u_last", u_last)
    set_(o, "neighbor_u", nu)
    rows, values = _NONE[d]
    set_(o, "obstacle_x", rows)
    set_(o, "obstacle_radius", values)
    set_(o, "obstacle_u", rows)
    set_(o, "limit_A", rows)
    set_(o, "limit_b", values)
    return True


@njit(cache=True)
def _all_unit(flat):  # noqa: ANN001, ANN202
    """Every value in [0, 1] (False for NaN)."""
    for v in flat:
        if not (v >= 0.0 and v <= 1.0):
            return False
    return True


@njit(cache=True)
def _all_valid(x, goal, r, Q, u_last, nx, nr, nu):  # noqa: ANN001, ANN202
    """Every value finite and within ±MAX_MAGNITUDE, radii > 0, Q a rotation: the fast path's one check."""
    if not (r > 0.0 and r <= MAX_MAGNITUDE):
        return False
    if not (all_finite(x) and all_finite(goal) and all_finite(u_last) and all_finite(nr)):
        return False
    if not (all_finite(Q.reshape(-1)) and all_finite(nx.reshape(-1)) and all_finite(nu.reshape(-1))):
        return False
    return all_positive(nr) and is_rotation(Q)


@dataclass
class ObservationBatch:
    """Observations of N agents, agent axis first, sensed others padded to K.

    Attributes:
        x: positions (N, d).  goal: goals (N, d).  radius: radii (N,).  Q: rotations (N, d, d).
        u_last: last applied velocities (N, d).
        other_x: positions of the sensed others (N, K, d); padding slots hold arbitrary finite values.
        other_radius: their radii (N, K).  other_u: their last velocities (N, K, d), zero for obstacles.
        other_risk: their broadcast risk (N, K) (NaN where unknown).  other_static: obstacle slots (N, K).
        other_waiting: their broadcast ``waiting`` (N, K) ∈ [0, 1]; None: zero (nothing broadcast).
        mask: (N, K) True where a slot holds a sensed other.
        limit_A, limit_b: each agent's robot-limit rows limit_A[i] u ≤ limit_b[i], (N, L, d) and (N, L), or None.
    """

    x: Array
    goal: Array
    radius: Array
    Q: Array
    u_last: Array
    other_x: Array
    other_radius: Array
    other_u: Array
    other_risk: Array
    other_static: NDArray[np.bool_]
    mask: NDArray[np.bool_]
    limit_A: Array | None = None
    limit_b: Array | None = None
    other_waiting: Array | None = None

    @property
    def n_agents(self) -> int:
        return int(self.x.shape[0])

    @property
    def dim(self) -> int:
        return int(self.x.shape[1])

    def validate(self) -> None:
        """Check shapes, finiteness and radii; raise :class:`InvalidInputError` naming the bad value."""
        n, d = self.x.shape
        k = self.mask.shape[1] if self.mask.ndim == 2 else -1
        expected = {
            "goal": (n, d), "radius": (n,), "Q": (n, d, d), "u_last": (n, d), "other_x": (n, k, d),
            "other_radius": (n, k), "other_u": (n, k, d), "other_risk": (n, k), "other_static": (n, k),
            "mask": (n, k),
        }
        if (self.limit_A is None) != (self.limit_b is None):
            raise InvalidInputError("limit_A and limit_b come together; give both or neither")
        if self.other_waiting is not None:
            expected["other_waiting"] = (n, k)
        if self.limit_b is not None:
            n_lim = self.limit_b.shape[-1] if self.limit_b.ndim == 2 else -1
            expected.update({"limit_A": (n, n_lim, d), "limit_b": (n, n_lim)})
        for name, shape in expected.items():
            got = getattr(self, name).shape
            if got != shape:
                raise InvalidInputError(f"{name} must have shape {shape} for N={n}, K={k}, d={d}. Got {got}")
        for name in ("x", "goal", "radius", "Q", "u_last", "other_x", "other_radius", "other_u", "limit_A",
                     "limit_b"):
            if getattr(self, name) is not None:
                check_finite(name, getattr(self, name))
        check_radius("radius", self.radius)
        check_radius("other_radius", np.where(self.mask, self.other_radius, 1.0))
        if self.other_waiting is not None:
            check_unit("other_waiting", np.where(self.mask, self.other_waiting, 0.0))

    def arrays(self) -> ObsArrays:
        """The arrays as the compiled kernels read them (C-contiguous)."""
        c_ = np.ascontiguousarray
        return ObsArrays(c_(self.x, dtype=float), c_(self.goal, dtype=float), c_(self.radius, dtype=float),
                         c_(self.Q, dtype=float), c_(self.u_last, dtype=float), c_(self.other_x, dtype=float),
                         c_(self.other_radius, dtype=float), c_(self.other_u, dtype=float),
                         c_(self.other_risk, dtype=float), self.waiting_array(), c_(self.other_static, dtype=np.bool_),
                         c_(self.mask, dtype=np.bool_), *self.limit_arrays())

    def waiting_array(self) -> Array:
        """other_waiting (N, K), zeros where none was broadcast."""
        if self.other_waiting is None:
            return np.zeros(self.mask.shape)
        return np.ascontiguousarray(self.other_waiting, dtype=float)

    @property
    def n_limits(self) -> int:
        """L, the number of robot-limit rows per agent."""
        return 0 if self.limit_b is None else int(self.limit_b.shape[1])

    def limit_arrays(self) -> tuple[Array, Array]:
        """(limit_A (N, L, d), limit_b (N, L)), empty (L = 0) without limits."""
        if self.limit_A is None or self.limit_b is None:
            n, d = self.x.shape
            return np.zeros((n, 0, d)), np.zeros((n, 0))
        return np.ascontiguousarray(self.limit_A, dtype=float), np.ascontiguousarray(self.limit_b, dtype=float)

    @classmethod
    def single(cls, o: Observation) -> ObservationBatch:
        """A batch of one agent (N = 1), without copying loops: the per-robot path."""
        nx, ox = np.asarray(o.neighbor_x), np.asarray(o.obstacle_x)  # arrays after Observation.__post_init__
        kn, km = nx.shape[0], ox.shape[0]
        risk = np.full(kn + km, np.nan)
        if o.neighbor_risk is not None:
            risk[:kn] = o.neighbor_risk
        static = np.zeros(kn + km, dtype=bool)
        static[kn:] = True
        wait = None
        if o.neighbor_waiting is not None:
            wait = np.zeros((1, kn + km))
            wait[0, :kn] = o.neighbor_waiting
        return cls(
            x=o.x[None], goal=np.asarray(o.goal)[None], radius=np.array([o.radius]), Q=np.asarray(o.Q)[None],
            u_last=np.asarray(o.u_last)[None], other_x=np.concatenate([nx, ox])[None],
            other_radius=np.concatenate([np.asarray(o.neighbor_radius), np.asarray(o.obstacle_radius)])[None],
            other_u=np.concatenate([np.asarray(o.neighbor_u), np.asarray(o.obstacle_u)])[None], other_risk=risk[None],
            other_static=static[None], mask=np.ones((1, kn + km), dtype=bool),
            limit_A=np.asarray(o.limit_A)[None] if len(np.asarray(o.limit_b)) else None,
            limit_b=np.asarray(o.limit_b)[None] if len(np.asarray(o.limit_b)) else None, other_waiting=wait,
        )

    @classmethod
    def from_observations(cls, observations: Sequence[Observation]) -> ObservationBatch:
        """Stack single-agent observations (all of one dimension) into a padded batch."""
        if not observations:
            raise InvalidInputError("at least one observation is required")
        d = observations[0].x.shape[0]
        if any(o.x.shape[0] != d for o in observations):
            raise InvalidInputError("all observations must have the same dimension d")
        n = len(observations)
        counts = [o.neighbor_x.shape[0] + o.obstacle_x.shape[0] for o in observations]  # type: ignore[union-attr]
        k = max(counts)
        other_x = np.zeros((n, k, d))
        other_r = np.ones((n, k))
        other_u = np.zeros((n, k, d))
        other_risk = np.full((n, k), np.nan)
        other_wait = np.zeros((n, k))
        static = np.zeros((n, k), dtype=bool)
        mask = np.zeros((n, k), dtype=bool)
        for i, o in enumerate(observations):
            kn = o.neighbor_x.shape[0]  # type: ignore[union-attr]
            km = o.obstacle_x.shape[0]  # type: ignore[union-attr]
            other_x[i, :kn] = o.neighbor_x
            other_x[i, kn:kn + km] = o.obstacle_x
            other_r[i, :kn] = o.neighbor_radius
            other_r[i, kn:kn + km] = o.obstacle_radius
            other_u[i, kn:kn + km] = o.obstacle_u
            other_u[i, :kn] = o.neighbor_u
            if o.neighbor_risk is not None:
                other_risk[i, :kn] = o.neighbor_risk
            if o.neighbor_waiting is not None:
                other_wait[i, :kn] = o.neighbor_waiting
            static[i, kn:kn + km] = True
            mask[i, :kn + km] = True
        batch = cls(
            x=np.stack([o.x for o in observations]),
            goal=np.stack([o.goal for o in observations]),
            radius=np.array([o.radius for o in observations]),
            Q=np.stack([np.asarray(o.Q) for o in observations]),
            u_last=np.stack([np.asarray(o.u_last) for o in observations]),
            other_x=other_x, other_radius=other_r, other_u=other_u, other_risk=other_risk,
            other_static=static, mask=mask, other_waiting=other_wait,
        )
        n_lim = max(o.limit_b.shape[0] for o in observations)  # type: ignore[union-attr]
        if n_lim:  # padded with the trivial row 0·u ≤ 1
            batch.limit_A, batch.limit_b = np.zeros((n, n_lim, d)), np.ones((n, n_lim))
            for i, o in enumerate(observations):
                L = o.limit_b.shape[0]  # type: ignore[union-attr]
                batch.limit_A[i, :L], batch.limit_b[i, :L] = o.limit_A, o.limit_b
        return batch
