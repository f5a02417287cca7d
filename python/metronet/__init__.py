"""metronet: large-scale dimensional metrology.

Public API: `fit_transform` and `Transformation` (station transformations),
`Helmert`, and the `MetronetError` hierarchy. Units: millimetres and radians;
conventions in rust/core/src/conventions.rs.
"""
# Layer rule: this package may import metronet._core; _core imports nothing from here but errors.

from .errors import ConvergenceError, InputError, InternalError, MetronetError, Problem, UndeterminedError
from .helmert import Helmert
from .network import Network, NetworkResult, load_network
from .transform import Transformation, TransformFit, fit_affine_indirect, fit_transform

__version__ = "0.1.0"

__all__ = [
    "ConvergenceError",
    "Helmert",
    "InputError",
    "InternalError",
    "MetronetError",
    "Network",
    "NetworkResult",
    "Problem",
    "TransformFit",
    "Transformation",
    "UndeterminedError",
    "fit_affine_indirect",
    "fit_transform",
    "load_network",
]
