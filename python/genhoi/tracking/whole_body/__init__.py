"""Torque-only whole-body control (issue 11): the ``whole_body`` controller — the holosoma
policy's walk on a progress clock (:mod:`.walk`), the walk → stance handover (:mod:`.handover`),
the stance inverse-dynamics QP and its grasp-force regulation (:mod:`.stance`, :mod:`.qp`,
:mod:`.grasp`), joined in :class:`WholeBodyController` (:mod:`.controller`)."""

from __future__ import annotations

from .controller import Phase, WholeBodyController
from .grasp import GraspForceGains, GraspForceRegulator, GraspState, HandContactReading, read_hand_contacts
from .handover import HandoverDetector, HandoverGains, TorqueRamp, foot_loads
from .qp import InverseDynamicsQp, ProxsuiteBackend, QpProblem, QpSolution, QpsolversBackend, QpStatus, QpWeights
from .stance import FootGeometry, StanceController, StanceSolveInfo, StanceTarget, foot_geometry
from .stance_gains import StanceGains
from .walk import (
    ReferenceClock,
    WalkGains,
    WalkPhase,
    reference_reach_onset,
    reference_squat_onset,
    reference_stop_time,
)

__all__ = [
    "FootGeometry",
    "GraspForceGains",
    "GraspForceRegulator",
    "GraspState",
    "HandContactReading",
    "HandoverDetector",
    "HandoverGains",
    "InverseDynamicsQp",
    "Phase",
    "ProxsuiteBackend",
    "QpProblem",
    "QpSolution",
    "QpStatus",
    "QpWeights",
    "QpsolversBackend",
    "ReferenceClock",
    "StanceController",
    "StanceGains",
    "StanceSolveInfo",
    "StanceTarget",
    "TorqueRamp",
    "WalkGains",
    "WalkPhase",
    "WholeBodyController",
    "foot_geometry",
    "foot_loads",
    "read_hand_contacts",
    "reference_reach_onset",
    "reference_squat_onset",
    "reference_stop_time",
]
