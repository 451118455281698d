"""Shared fixtures."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def g1():
    import genhoi

    return genhoi.Robot.g1()


@pytest.fixture(scope="session")
def g1_mujoco(g1):
    """The vendored MJCF compiled with the floor its contact pairs expect."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(g1.mjcf_path))
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
    model = spec.compile()
    return model


def random_qpos(robot, rng: np.random.Generator) -> np.ndarray:
    """A random configuration: root anywhere near the origin, any orientation, joints within limits."""
    qpos = robot.default_qpos()
    qpos[:3] = rng.normal(size=3)
    quaternion = rng.normal(size=4)
    qpos[3:7] = quaternion / np.linalg.norm(quaternion)
    limits = robot.joint_limits
    qpos[7:] = rng.uniform(limits[:, 0], limits[:, 1])
    return qpos
