"""reebpose: markerless human motion capture from 3D shape.

A Reeb-graph skeleton of the body surface (integral geodesic mu) gives each
body part's rough direction; an articulated 11-cylinder model is fitted part
by part from the waist outward (Miyamoto, Sumi, Matsuyama, Kyoto University).
"""

from __future__ import annotations

__version__ = "0.1.0"

from .body import BodyModel  # noqa: E402
from .core import (  # noqa: E402
    JOINT_NAMES,
    TIP_NAMES,
    Camera,
    Cameras,
    Cylinder,
    FrameResult,
    Grid,
    Mesh,
    Pose,
    ReebGraph,
    SequenceInfo,
    Voxels,
)
from .errors import EstimationError, FormatError, InputError, ReebposeError  # noqa: E402
from .io import load, save  # noqa: E402

__all__ = [
    "JOINT_NAMES", "TIP_NAMES", "Camera", "Cameras", "Cylinder", "FrameResult", "Grid", "Mesh", "Pose",
    "ReebGraph", "SequenceInfo", "Voxels", "EstimationError", "FormatError", "InputError", "ReebposeError",
    "load", "save", "BodyModel",
]
