"""metronet: large-scale dimensional metrology.

Public API: `fit_transform` and `Transformation` (station transformations),
`load_network`, `Network` and `NetworkResult` (network adjustment),
`target` (laser-target poses), `Helmert`, and the `MetronetError`
hierarchy. Units: millimetres and radians; conventions in
rust/core/src/conventions.rs.

Layers (docs/architecture.md): this package's top-level modules are the API;
`io` (files), `documents` (the three documents), `cad` (STEP, DXF, point
lists) and `simulate` are adapters; `cli` is the command line.
"""
# Layer rule: the API may import metronet._core and metronet.io; _core
# imports nothing from here but errors.

from . import _core
from .errors import (
    ConflictingOptionsError,
    ConvergenceError,
    DatumDefectError,
    InputError,
    InternalError,
    MetronetError,
    Problem,
    RankDeficiencyError,
    ShapeError,
    TooFewPointsError,
    UndeterminedError,
    UnknownOptionError,
)
from .helmert import Helmert
from .network import Network, NetworkResult, load_network
from .transform import Transformation, TransformFit, fit_affine_indirect, fit_transform

#: the workspace's version (Cargo.toml), which the wheel's metadata carries too
__version__ = _core.__version__

__all__ = [
    "ConflictingOptionsError",
    "ConvergenceError",
    "DatumDefectError",
    "Helmert",
    "InputError",
    "InternalError",
    "MetronetError",
    "Network",
    "NetworkResult",
    "Problem",
    "RankDeficiencyError",
    "ShapeError",
    "TooFewPointsError",
    "TransformFit",
    "Transformation",
    "UndeterminedError",
    "UnknownOptionError",
    "fit_affine_indirect",
    "fit_transform",
    "load_network",
]
