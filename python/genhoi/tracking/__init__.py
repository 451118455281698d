"""Closed-loop tracking of a reference trajectory in MuJoCo (paper Sec. III-D).

Controllers (chosen by name with :func:`get_controller`):

- ``assisted`` (default): joint PD + a root spring–damper wrench — an evaluation aid, not a
  balance controller; works for every motion.
- ``policy``: the pretrained holosoma G1 29-DoF locomotion policy (ONNX) for the lower body,
  driven by velocity commands from a root-position tracking law; upper body from the reference.
"""

from __future__ import annotations

from .assisted import AssistedController, RootSpringGains
from .bindings import OBJECT_BODY, SceneBindings
from .controller import Controller, controller_names, get_controller, register_controller
from .policy import PolicyController, RootTrackingLaw
from .reference import RootNoise, SampledReference
from .render import render_rollout
from .rollout import Rollout
from .simulation import hand_object_collision_enabled, prepare_model

__all__ = [
    "Controller",
    "get_controller",
    "register_controller",
    "controller_names",
    "AssistedController",
    "RootSpringGains",
    "RootNoise",
    "Rollout",
    "SampledReference",
    "SceneBindings",
    "OBJECT_BODY",
    "prepare_model",
    "hand_object_collision_enabled",
    "render_rollout",
    "PolicyController",
    "RootTrackingLaw",
]
