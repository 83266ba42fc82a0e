"""slenderflight: aeroelastic flight of slender two-section vehicles with joint freeplay.

The pipeline, one public function per arrow::

    load_case(path) -> Case -> assemble(case) -> Model -> simulate(model) -> Trajectory
"""

from slenderflight.assembly import Model, assemble
from slenderflight.case import Case
from slenderflight.io import CaseError, case_from_dict, load_case, write_case
from slenderflight.paper_case import paper_case
from slenderflight.results import Status, Trajectory
from slenderflight.simulation import simulate

__all__ = [
    "Case",
    "CaseError",
    "Model",
    "Status",
    "Trajectory",
    "assemble",
    "case_from_dict",
    "load_case",
    "paper_case",
    "simulate",
    "write_case",
]

__version__ = "0.1.0"
