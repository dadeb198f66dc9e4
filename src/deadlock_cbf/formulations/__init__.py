"""Formulations: how an agent's observation becomes its QP (rows, cost) and how its internal state evolves.

* ``paper`` — Eq. 7 / Eq. 20 exactly as the paper writes them (:mod:`.paper`).
* ``roundabout`` — the library's deadlock-free default (:mod:`.roundabout`, docs/formulation.md).
"""

from .base import Extras, Formulation
from .paper import PaperFormulation
from .roundabout import RoundaboutFormulation

FORMULATIONS: dict[str, type[Formulation]] = {"paper": PaperFormulation, "roundabout": RoundaboutFormulation}

__all__ = ["Extras", "Formulation", "FORMULATIONS", "PaperFormulation", "RoundaboutFormulation"]
