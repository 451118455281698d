"""genhoi: a Unitree G1 humanoid imitates one generated video to grasp, carry and lift
objects, with no task-specific training (the GenHOI method).

The numeric core (kinematics, mesh queries, the bounded Levenberg–Marquardt solver and
trajectory smoothing) is Rust (`genhoi._core`); this package orchestrates the pipeline.

What a user calls is exported here: the robot (:class:`Robot`, :class:`RobotSpec`), the object mesh
(:class:`Mesh`), motions (:class:`Trajectory`), the solver (:func:`solve_terminal`, :func:`smooth_tail`,
:func:`retarget`, :func:`solve_ik`), the pipeline (:func:`run`, :class:`RunConfig`), its constraints record
(:class:`Constraints`) and every error. The stages' internals stay in their packages (``genhoi.perception``,
``genhoi.extraction``, ``genhoi.sim``, ``genhoi.tracking``, …).
"""

from __future__ import annotations

import importlib as _importlib
import warnings as _warnings

from . import _core, _moved
from . import errors as _errors
from .config import Method, RunConfig
from .errors import *  # noqa: F403  (every error class: errors.__all__)
from .extraction.records import Constraints
from .mesh import Mesh, RaySelection
from .optimize import (
    ActiveBound,
    IKResult,
    IKTarget,
    Reach,
    Retargeted,
    RootPath,
    SolverOptions,
    SolveStatus,
    TerminalConstraints,
    TerminalParams,
    TerminalResult,
    retarget,
    retarget_batch,
    retarget_with_result,
    smooth_tail,
    solve_ik,
    solve_terminal,
)
from .pipeline import RunResult, run
from .robot import ContactFrame, Robot, RobotSpec, g1_spec
from .trajectory import Trajectory

__version__ = _core.__version__
_moved.install()

#: names this package exported before (perception internals and mesh query records) → their module; reading
#: one still works for one release, with a DeprecationWarning
_FORMER_EXPORTS = {
    "G1_HAND_RGB": "genhoi.robot",
    "ColourThresholds": "genhoi.perception.visibility",
    "Visibility": "genhoi.perception.visibility",
    "VisibilityThresholds": "genhoi.perception.visibility",
    "hand_visibility": "genhoi.perception.visibility",
    "ContactRefinement": "genhoi.perception.contacts",
    "RefinementRule": "genhoi.perception.contacts",
    "refine_contact": "genhoi.perception.contacts",
    "ClosestPoints": "genhoi.mesh",
    "RayHits": "genhoi.mesh",
    "RayIntersections": "genhoi.mesh",
}


def __getattr__(name: str):
    module = _FORMER_EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'genhoi' has no attribute {name!r}")
    _warnings.warn(f"genhoi.{name} is deprecated: import it from {module}", DeprecationWarning, stacklevel=2)
    return getattr(_importlib.import_module(module), name)


__all__ = [
    "__version__",
    *_errors.__all__,
    "ContactFrame",
    "Robot",
    "RobotSpec",
    "g1_spec",
    "Trajectory",
    "Mesh",
    "RaySelection",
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
    "Method",
    "RunConfig",
    "RunResult",
    "run",
    "Constraints",
]
