"""Property-based fuzz of the binding and the file loaders (issue 13): generated bad inputs —
wrong shapes and dtypes, NaN/inf, degenerate meshes, non-rigid poses, malformed files — never
abort the interpreter (a Rust panic would surface as ``pyo3_runtime.PanicException``, a
``BaseException``) and every failure is a :class:`~genhoi.errors.GenhoiError`.

Each test draws ``EXAMPLES`` inputs (derandomized, so every CI run draws the same ones); with the
``TESTS`` below that is ``len(TESTS) × EXAMPLES ≥ 1000`` bad inputs per run.
"""

from __future__ import annotations

import json
import pickle
import tempfile
import zipfile
from pathlib import Path

import genhoi
import numpy as np
import pytest
import trimesh
from genhoi import _core
from genhoi.errors import GenhoiError
from genhoi.trajectory import Trajectory
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

EXAMPLES = 150
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])  # fmt: skip

BOX = trimesh.creation.box((0.2, 0.3, 0.4))
ROBOT = genhoi.Robot.g1()

finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)
dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint8, np.bool_, np.complex128, object, "U3"])


@st.composite
def arrays(draw, max_dims: int = 3, max_side: int = 6):
    """Arrays of any small shape and dtype, with NaN/inf among the floats."""
    shape = draw(hnp.array_shapes(min_dims=0, max_dims=max_dims, min_side=0, max_side=max_side))
    dtype = draw(dtypes)
    if dtype in (np.float64, np.float32):
        return draw(hnp.arrays(dtype, shape, elements=st.floats(allow_nan=True, allow_infinity=True, width=32)))
    if dtype is object:
        return np.array(draw(st.lists(st.one_of(st.none(), st.text(max_size=3), st.integers()), max_size=6)),
                        dtype=object)  # fmt: skip
    if dtype == "U3":
        return np.array(draw(st.lists(st.text(max_size=3), max_size=6)), dtype="U3")
    return draw(hnp.arrays(dtype, shape))


anything = st.one_of(arrays(), st.none(), st.text(max_size=5), st.integers(), finite_or_not,
                     st.lists(finite_or_not, max_size=5), st.dictionaries(st.text(max_size=3), st.integers(),
                                                                          max_size=2))  # fmt: skip


def _typed_or_ok(call) -> None:
    """``call()`` succeeds or raises a GenhoiError; anything else (incl. a panic) fails the test."""
    try:
        call()
    except GenhoiError:
        pass
    except BaseException as error:
        if isinstance(error, KeyboardInterrupt):
            raise
        pytest.fail(f"{type(error).__module__}.{type(error).__name__}: {error}"[:500])


@st.composite
def meshes(draw):
    """Vertex/face arrays: mostly broken (NaN, out-of-range or negative indices, degenerate,
    empty, wrong widths), sometimes valid."""
    kind = draw(st.sampled_from(["random", "nan", "index", "degenerate", "empty", "width", "valid"]))
    vertices, faces = np.array(BOX.vertices), np.array(BOX.faces)
    if kind == "random":
        return draw(arrays()), draw(arrays())
    if kind == "nan":
        vertices[draw(st.integers(0, len(vertices) - 1)), draw(st.integers(0, 2))] = draw(
            st.sampled_from([np.nan, np.inf, -np.inf])
        )
    elif kind == "index":
        faces[draw(st.integers(0, len(faces) - 1)), draw(st.integers(0, 2))] = draw(
            st.sampled_from([-1, len(vertices), 2**31, -(2**40)])
        )
    elif kind == "degenerate":
        vertices = np.zeros_like(vertices) + draw(st.floats(-1, 1))
        vertices[:, 0] = np.linspace(0, 1, len(vertices)) * draw(st.sampled_from([0.0, 1.0]))
    elif kind == "empty":
        vertices, faces = vertices[:0], faces[:0]
    elif kind == "width":
        vertices = vertices[:, :2]
    return vertices, faces


@FUZZ
@given(meshes())
def test_mesh_construction(arrays_pair):
    vertices, faces = arrays_pair
    _typed_or_ok(lambda: _core.Mesh(vertices, faces))
    _typed_or_ok(lambda: genhoi.Mesh(vertices, faces))


poses = st.one_of(
    arrays(max_dims=3),
    hnp.arrays(np.float64, (4, 4), elements=st.floats(-3, 3)),  # almost never rigid
    st.builds(lambda scale: np.diag([scale, scale, scale, 1.0]), st.floats(0.1, 10)),
    st.none(),
)


@FUZZ
@given(points=anything, directions=anything, pose=poses, max_distance=finite_or_not,
       selection=st.sampled_from(["first", "last", "middle", ""]))  # fmt: skip
def test_mesh_queries(points, directions, pose, max_distance, selection):
    mesh = genhoi.Mesh.from_trimesh(BOX)
    _typed_or_ok(lambda: mesh.closest(points, pose))
    _typed_or_ok(lambda: mesh.closest_points(points, pose))
    _typed_or_ok(lambda: mesh.contains(points, pose))
    _typed_or_ok(lambda: mesh.signed_distance(points, pose))
    _typed_or_ok(lambda: mesh.cast(points, directions, max_distance, pose, selection))
    _typed_or_ok(lambda: mesh.ray_all_hits(points, directions, max_distance, pose))
    _typed_or_ok(lambda: mesh._core.cast(points, directions, max_distance, pose, selection))


@FUZZ
@given(qpos=anything, state=anything, links=st.one_of(st.none(), st.lists(st.text(max_size=6), max_size=2)))
def test_robot_kinematics(qpos, state, links):
    _typed_or_ok(lambda: ROBOT.forward_kinematics(qpos, links))
    _typed_or_ok(lambda: ROBOT.hand_poses(qpos))
    _typed_or_ok(lambda: ROBOT.hand_jacobian(qpos))
    _typed_or_ok(lambda: ROBOT.state_from_qpos(qpos))
    _typed_or_ok(lambda: ROBOT.qpos_from_state(qpos, state))


def _near_valid_qpos(draw) -> np.ndarray:
    qpos = ROBOT.default_qpos()
    index = draw(st.integers(0, len(qpos) - 1))
    qpos[index] = draw(st.sampled_from([np.nan, np.inf, 1e300, -5.0, 0.0]))
    return qpos


@FUZZ
@given(data=st.data(), targets=anything, key_frame=st.one_of(st.integers(-3, 50), finite_or_not, st.text(max_size=2)),
       window=st.one_of(st.integers(-2, 100), finite_or_not))  # fmt: skip
def test_solver_and_smoothing(data, targets, key_frame, window):
    qpos = data.draw(st.one_of(anything, st.builds(lambda: None).map(lambda _: _near_valid_qpos(data.draw))))
    _typed_or_ok(lambda: genhoi.solve_terminal(ROBOT, qpos, targets))
    trajectory = data.draw(st.one_of(anything, st.just(np.tile(ROBOT.default_qpos(), (20, 1)))))
    _typed_or_ok(lambda: genhoi.smooth_tail(trajectory, key_frame, qpos, window=window, robot=ROBOT))


@FUZZ
@given(qpos=anything, fps=st.one_of(anything, st.booleans()))
def test_trajectory_construction(qpos, fps):
    _typed_or_ok(lambda: Trajectory(qpos, fps))
    _typed_or_ok(lambda: Trajectory(np.tile(ROBOT.default_qpos(), (3, 1)), fps).resample(fps))


@st.composite
def gmr_pickles(draw):
    """Bytes a GMR ``.pkl`` might hold: random bytes, truncated real pickles, GMR dicts with bad
    values, and pickles naming globals outside numpy's reconstruction functions."""
    kind = draw(st.sampled_from(["bytes", "truncated", "bad values", "global"]))
    motion = {"fps": 30.0, "root_pos": np.zeros((5, 3)), "root_rot": np.tile([0, 0, 0, 1.0], (5, 1)),
              "dof_pos": np.zeros((5, 29))}  # fmt: skip
    if kind == "bytes":
        return draw(st.binary(max_size=200))
    if kind == "truncated":
        blob = pickle.dumps(motion, protocol=draw(st.integers(0, 5)))
        return blob[: draw(st.integers(0, len(blob) - 1))]
    if kind == "bad values":
        key = draw(st.sampled_from(sorted(motion)))
        motion[key] = draw(anything)
        return pickle.dumps(motion, protocol=draw(st.integers(0, 5)))
    module, name = draw(st.sampled_from([("os", "system"), ("builtins", "eval"), ("subprocess", "Popen"),
                                          ("numpy", "load"), ("numpy.core.multiarray", "frombuffer"),
                                          ("builtins", "getattr"), ("posix", "system")]))  # fmt: skip
    return b"c" + f"{module}\n{name}\n".encode() + b"(S'true'\ntR."  # protocol 0: module.name('true')


@st.composite
def npz_files(draw):
    """``.npz`` bytes: random, truncated, object arrays, wrong keys and shapes."""
    kind = draw(st.sampled_from(["bytes", "zip of text", "arrays"]))
    if kind == "bytes":
        return draw(st.binary(max_size=200))
    buffer = tempfile.SpooledTemporaryFile()
    if kind == "zip of text":
        with zipfile.ZipFile(buffer, "w") as archive:
            archive.writestr("qpos.npy", draw(st.binary(max_size=80)))
    else:
        entries = draw(st.dictionaries(st.sampled_from(["qpos", "fps", "joint_names", "joint_pos", "body_pos_w",
                                                        "body_quat_w"]), arrays(), min_size=1, max_size=4))  # fmt: skip
        np.savez(buffer, **entries)
    buffer.seek(0)
    return buffer.read()


@st.composite
def text_files(draw):
    """CSV / OBJ / JSON text: random text, numbers with NaN, truncated."""
    rows = draw(st.lists(st.lists(st.one_of(finite_or_not.map(repr), st.text(max_size=3)), max_size=40),
                         max_size=5))  # fmt: skip
    return draw(st.one_of(st.text(max_size=200), st.just("\n".join(",".join(row) for row in rows)),
                          st.just("\n".join("v " + " ".join(row[:3]) for row in rows) + "\nf 1 2 3\n")))  # fmt: skip


@FUZZ
@given(pickled=gmr_pickles(), npz=npz_files(), text=text_files())
def test_file_loaders(pickled, npz, text):
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        (folder / "m.pkl").write_bytes(pickled)
        (folder / "m.npz").write_bytes(npz)
        (folder / "m.csv").write_text(text)
        (folder / "m.obj").write_text(text)
        (folder / "m.json").write_text(text)
        _typed_or_ok(lambda: Trajectory.from_gmr_pickle(folder / "m.pkl"))
        _typed_or_ok(lambda: Trajectory.from_file(folder / "m.pkl"))
        _typed_or_ok(lambda: Trajectory.load(folder / "m.npz"))
        _typed_or_ok(lambda: Trajectory.from_hdmi_npz(folder / "m.npz"))
        _typed_or_ok(lambda: Trajectory.from_csv(folder / "m.csv"))
        _typed_or_ok(lambda: Trajectory.from_file(folder / "m.json"))
        _typed_or_ok(lambda: genhoi.Mesh.from_file(folder / "m.obj"))


@FUZZ
@given(record=st.recursive(st.one_of(st.none(), st.booleans(), finite_or_not, st.text(max_size=4)),
                           lambda children: st.lists(children, max_size=3)
                           | st.dictionaries(st.text(max_size=6), children, max_size=4), max_leaves=12))  # fmt: skip
def test_json_records(record):
    from genhoi.camera import Camera
    from genhoi.extraction import Constraints

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "record.json"
        path.write_text(json.dumps(record))
        _typed_or_ok(lambda: Camera.from_json(path))
        _typed_or_ok(lambda: Constraints.load(path))


TESTS = [test_mesh_construction, test_mesh_queries, test_robot_kinematics, test_solver_and_smoothing,
         test_trajectory_construction, test_file_loaders, test_json_records]  # fmt: skip


def test_the_fuzz_draws_at_least_1000_inputs():
    assert len(TESTS) * EXAMPLES >= 1000
