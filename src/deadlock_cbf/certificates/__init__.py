"""Replaceable certificates: the extended CLF, the pairwise barrier, the deadlock measure, h_D and the risk."""

from .auxiliary import AuxiliaryTerms, auxiliary_barrier, psi
from .base import (
    Barrier,
    BarrierTerms,
    CLFTerms,
    DeadlockMeasure,
    DeadlockTerms,
    ExtendedCLF,
)
from .cbf import DistanceBarrier
from .clf import RotatedQuadraticCLF
from .collinearity import PairwiseCollinearity
from .risk import cbf_risk, indicator

__all__ = [
    "AuxiliaryTerms",
    "Barrier",
    "BarrierTerms",
    "CLFTerms",
    "DeadlockMeasure",
    "DeadlockTerms",
    "DistanceBarrier",
    "ExtendedCLF",
    "PairwiseCollinearity",
    "RotatedQuadraticCLF",
    "auxiliary_barrier",
    "cbf_risk",
    "indicator",
    "psi",
]
