"""The tracking stage's interface: a :class:`Controller` runs a reference trajectory in a
MuJoCo scene and returns a :class:`~genhoi.tracking.rollout.Rollout`. Backends are chosen by
name with :func:`get_controller`."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import mujoco

from ..registry import Registry
from ..robot import RobotSpec
from ..trajectory import Trajectory
from .rollout import Rollout
from .task import TrackingTask


class Controller(ABC):
    """Tracks a reference robot trajectory in a MuJoCo scene.

    Implementations take a compiled ``mujoco.MjModel`` holding the robot (and optionally a free
    body named ``object``), never modify it (they simulate a copy), and are deterministic for a
    given ``seed``. An instance runs one rollout at a time (it keeps the run's state); use one
    instance per thread or process.
    """

    #: registry name
    name: str = ""

    @abstractmethod
    def run(
        self,
        model: mujoco.MjModel,
        trajectory: Trajectory,
        object_support_height: float,
        *,
        seed: int = 0,
        duration_s: float | None = None,
        spec: RobotSpec | None = None,
        task: TrackingTask | None = None,
    ) -> Rollout:
        """Simulates the closed loop.

        Args:
            model: the scene; the object starts at its pose in ``model.qpos0``.
            trajectory: the reference, ``qpos (T, 36)`` at ``trajectory.fps``; the robot starts at
                its first frame (the controller may adapt joints it controls itself).
            object_support_height: height of the surface the object rests on (m, world).
            seed: seed of every random draw of the controller.
            duration_s: simulated time; default: the trajectory's duration plus the controller's
                hold time (the last frame is held after the end).
            spec: robot facts (default: the G1).
            task: the task facts (contacts, object mass and friction, re-solve request); used by
                ``whole_body``, ignored by ``assisted`` and ``policy``.

        Returns:
            the recorded :class:`Rollout`.
        """


#: the controllers by name (each module registers its own with :func:`register_controller`)
CONTROLLERS: Registry[Controller] = Registry("controller")


def register_controller(name: str, factory: Callable[..., Controller]) -> None:
    """Makes ``factory(**config)`` available as ``get_controller(name, **config)``."""
    CONTROLLERS.register(name, factory)


def get_controller(name: str, **config) -> Controller:
    """The controller registered as ``name`` (``whole_body``, ``whole_body_carry``, ``policy`` or ``assisted``),
    built with ``config`` (keyword arguments of its constructor)."""
    _register_builtin()

    return CONTROLLERS.create(name, **config)


def controller_names() -> list[str]:
    """Registered controller names."""
    _register_builtin()
    return list(CONTROLLERS.names())


def _register_builtin() -> None:
    """Imports the built-in controllers' modules (registration side effects): ``whole_body_carry`` lives in
    :mod:`.whole_body.carry`, which nothing else on a bench's or a run's path imports since the carry schedule
    moved to :mod:`.whole_body.carry_schedule` (``genhoi bench --tasks carry``: unknown name)."""
    from . import assisted, policy, whole_body  # noqa: F401
    from .whole_body import carry  # noqa: F401


__all__ = ["Controller", "get_controller", "register_controller", "controller_names"]
