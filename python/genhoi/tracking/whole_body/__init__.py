"""Torque-only whole-body control (issue 11): the stance inverse-dynamics QP and its grasp-force
regulation (walking and handover join in :mod:`.walk`, :mod:`.handover`, :mod:`.controller`)."""

from __future__ import annotations

from .grasp import GraspForceGains, GraspForceRegulator, GraspState, HandContactReading, read_hand_contacts
from .qp import InverseDynamicsQp, ProxsuiteBackend, QpProblem, QpSolution, QpsolversBackend, QpStatus, QpWeights
from .stance import FootGeometry, StanceController, StanceGains, StanceSolveInfo, StanceTarget, foot_geometry

__all__ = [
    "FootGeometry",
    "GraspForceGains",
    "GraspForceRegulator",
    "GraspState",
    "HandContactReading",
    "InverseDynamicsQp",
    "ProxsuiteBackend",
    "QpProblem",
    "QpSolution",
    "QpStatus",
    "QpWeights",
    "QpsolversBackend",
    "StanceController",
    "StanceGains",
    "StanceSolveInfo",
    "StanceTarget",
    "foot_geometry",
    "read_hand_contacts",
]
