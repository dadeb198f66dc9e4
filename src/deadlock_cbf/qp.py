"""The shape of every agent's QP: where each family of rows sits, and a batch of N QPs.

Each agent i has its own QP over z = [u (d), ω (k), δ (1)] (Eq. 7 / Eq. 20; the rows are defined once, in
:mod:`deadlock_cbf.equations.rows`, and composed by the formulations).  Rows are laid out as
[CLF | CBF × K | aux × K | bounds × 2d | formulation extras | robot limits × L]; absent rows are masked, never
deleted, so that all agents' QPs share one shape.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

__all__ = ["QPBatch", "RowLayout"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RowLayout:
    """Where each family of rows sits in the stacked constraint matrix."""

    n_others: int  #: K
    dim: int  #: d
    n_rot: int  #: k
    bounded: bool  #: whether the 2d input-bound rows exist
    n_extra: int = 0  #: rows a formulation adds at the end (e.g. bounds on its rotation state)
    n_limits: int = 0  #: a robot profile's linear rows on u (:mod:`deadlock_cbf.limits`), last

    @cached_property  # a layout is immutable and shared (one per shape): the one-robot path reads these each cycle
    def n_vars(self) -> int:
        return self.dim + self.n_rot + 1

    @property
    def clf(self) -> int:
        return 0

    @property
    def cbf(self) -> slice:
        return slice(1, 1 + self.n_others)

    @property
    def aux(self) -> slice:
        return slice(1 + self.n_others, 1 + 2 * self.n_others)

    @property
    def bounds(self) -> slice:
        start = 1 + 2 * self.n_others
        return slice(start, start + (2 * self.dim if self.bounded else 0))

    @property
    def extra(self) -> slice:
        return slice(self.bounds.stop, self.bounds.stop + self.n_extra)

    @property
    def limits(self) -> slice:
        return slice(self.extra.stop, self.extra.stop + self.n_limits)

    @cached_property
    def n_rows(self) -> int:
        return self.limits.stop


@dataclass
class QPBatch:
    """N QPs  min ½ zᵀ diag(H_diag) z + fᵀz  s.t.  A z ≤ b  (rows where ``present``), with what the
    formulation reports beside them."""

    H_diag: Array  #: (N, n) diagonal of the Hessian
    f: Array  #: (N, n)
    A: Array  #: (N, m, n)
    b: Array  #: (N, m)
    present: NDArray[np.bool_]  #: (N, m)
    layout: RowLayout
    zeta: Array | None = None  #: (N,) indicator ζ_i used in the CLF row
    risk: Array | None = None  #: (N,) risk R_i
    degenerate: NDArray[np.bool_] | None = None  #: (N,) Remark 3 pre-check: a present auxiliary row has D ≈ 0
    axis: Array | None = None  #: (N, 3) axis of a scalar 3D rotation rate (None where unused)
