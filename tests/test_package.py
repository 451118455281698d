"""Package surface and the vendored assets."""

from __future__ import annotations

import mujoco
import numpy as np

import genhoi


def test_every_exported_name_exists():
    for name in genhoi.__all__:
        assert hasattr(genhoi, name), name


def test_errors_are_value_errors_where_they_should_be():
    assert issubclass(genhoi.ShapeError, ValueError) and issubclass(genhoi.ShapeError, genhoi.GenhoiError)
    assert issubclass(genhoi.UrdfError, genhoi.GenhoiError)
    assert issubclass(genhoi.UnknownNameError, KeyError)


def test_assets_ship_in_the_package():
    robot = genhoi.Robot.g1()
    assert robot.urdf_path.is_file() and robot.mjcf_path.is_file()
    folder = robot.mjcf_path.parent
    assert (folder / "LICENSE").is_file() and (folder / "README.md").is_file()
    size = sum(p.stat().st_size for p in folder.parent.rglob("*") if p.is_file())
    assert size < 20 * 1024 * 1024


def test_mjcf_compiles_and_steps_one_second_without_warnings(g1_mujoco):
    model = g1_mujoco
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    # hold a standing posture with PD through the motors so the second is meaningful
    target = np.zeros(model.nu)
    for _ in range(int(1.0 / model.opt.timestep)):
        data.ctrl[:] = np.clip(100.0 * (target - data.qpos[7:]) - 2.0 * data.qvel[6:], *model.actuator_ctrlrange.T)
        mujoco.mj_step(model, data)
    assert all(data.warning[i].number == 0 for i in range(len(data.warning)))
    assert np.isfinite(data.qpos).all()
    assert model.nq == 36 and model.nu == 29


def test_old_module_paths_warn_and_serve_the_moved_names():
    import importlib
    import sys
    import warnings

    from genhoi._moved import MOVED_MODULES

    for old, new in MOVED_MODULES.items():
        sys.modules.pop(old, None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            module = importlib.import_module(old)
        assert any(issubclass(w.category, DeprecationWarning) and new[0] in str(w.message) for w in caught), old
        for target_name in new:
            target = importlib.import_module(target_name)
            for name in target.__all__:
                assert getattr(module, name) is getattr(target, name), (old, name)
    from genhoi.extraction import ConstraintExtractor
    from genhoi.sim.depth import SimDepthEstimator

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from genhoi.depth import SimDepthEstimator as old_sim_depth
        from genhoi.extract import ConstraintExtractor as old_extractor
    assert old_sim_depth is SimDepthEstimator and old_extractor is ConstraintExtractor


def test_no_two_public_names_clash():
    """A name in the ``__all__`` of two genhoi modules is the same object (a re-export) or an equal constant."""
    import importlib
    import pkgutil
    import warnings

    seen: dict[str, tuple[str, object]] = {}
    clashes = []
    for info in pkgutil.walk_packages(genhoi.__path__, "genhoi."):
        if info.name.rsplit(".", 1)[-1].startswith("_"):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            module = importlib.import_module(info.name)
        for name in getattr(module, "__all__", []):
            value = getattr(module, name)
            first = seen.setdefault(name, (info.name, value))
            same = first[1] is value or (isinstance(value, (int, float, str, tuple)) and first[1] == value)
            if not same:
                clashes.append((name, first[0], info.name))
    assert clashes == []


def test_the_package_exports_what_a_user_calls():
    for name in (
        "Robot",
        "Mesh",
        "Trajectory",
        "solve_terminal",
        "smooth_tail",
        "retarget",
        "run",
        "RunConfig",
        "Constraints",
        "GenhoiError",
        "ExtractionError",
        "DepthFitError",
    ):
        assert name in genhoi.__all__, name
    for internal in ("Visibility", "hand_visibility", "refine_contact", "G1_HAND_RGB"):
        assert internal not in genhoi.__all__, internal
