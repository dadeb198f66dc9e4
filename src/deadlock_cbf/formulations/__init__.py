"""Formulations: how an agent's observation becomes its QP (rows, cost) and how its internal state evolves.

* ``paper`` — Eq. 7 / Eq. 20 exactly as the paper writes them (:mod:`.paper`).
* ``roundabout`` — the library's deadlock-free default (:mod:`.roundabout`, docs/formulation.md).

Adding one: a new module defining its gains record, compiled kernel and :class:`Formulation`, plus one line
here (docs/extending.md).
"""

from . import paper, roundabout
from .base import COMMON_PARAMETERS, METHOD_CODE, Formulation, foreign_parameters

#: every formulation by the name ``Params.formulation`` selects it with
FORMULATIONS: dict[str, Formulation] = {
    "paper": paper.FORMULATION,
    "roundabout": roundabout.FORMULATION,
}

__all__ = ["COMMON_PARAMETERS", "FORMULATIONS", "Formulation", "METHOD_CODE", "foreign_parameters"]
