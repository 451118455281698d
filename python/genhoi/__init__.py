"""genhoi: a Unitree G1 humanoid imitates one generated video to grasp, carry and lift
objects, with no task-specific training (the GenHOI method).

The numeric core (kinematics, mesh queries, the bounded Levenberg–Marquardt solver and
trajectory smoothing) is Rust (`genhoi._core`); this package orchestrates the pipeline.
"""

from __future__ import annotations

from . import _core, _moved
from .errors import (
    FileFormatError,
    GenhoiError,
    InvalidInputError,
    NonFiniteError,
    ShapeError,
    UnknownNameError,
    UrdfError,
)
from .errors import MeshError
from .mesh import ClosestPoints, Mesh, RayHits, RayIntersections, RaySelection
from .perception.contacts import ContactRefinement, RefinementRule, refine_contact
from .robot import ContactFrame, Robot, RobotSpec, g1_spec
from .trajectory import Trajectory
from .perception.visibility import G1_HAND_RGB, ColourThresholds, Visibility, VisibilityThresholds, hand_visibility
from .optimize import (
    ActiveBound,
    IKResult,
    IKTarget,
    SolverOptions,
    SolveStatus,
    solve_ik,
    Reach,
    Retargeted,
    RootPath,
    TerminalConstraints,
    TerminalParams,
    TerminalResult,
    retarget,
    retarget_batch,
    retarget_with_result,
    smooth_tail,
    solve_terminal,
)

__version__ = _core.__version__
_moved.install()

__all__ = [
    "__version__",
    "GenhoiError",
    "InvalidInputError",
    "ShapeError",
    "NonFiniteError",
    "UrdfError",
    "UnknownNameError",
    "FileFormatError",
    "ContactFrame",
    "Robot",
    "RobotSpec",
    "g1_spec",
    "Trajectory",
    "MeshError",
    "Mesh",
    "ClosestPoints",
    "RayHits",
    "RayIntersections",
    "RaySelection",
    "G1_HAND_RGB",
    "ColourThresholds",
    "Visibility",
    "VisibilityThresholds",
    "hand_visibility",
    "ContactRefinement",
    "RefinementRule",
    "refine_contact",
    "ActiveBound",
    "IKResult",
    "IKTarget",
    "SolverOptions",
    "SolveStatus",
    "solve_ik",
    "Reach",
    "Retargeted",
    "RootPath",
    "TerminalConstraints",
    "TerminalParams",
    "TerminalResult",
    "retarget",
    "retarget_batch",
    "retarget_with_result",
    "smooth_tail",
    "solve_terminal",
]
