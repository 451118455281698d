"""Type stubs of the Rust extension `genhoi._core` (see the Python wrappers for docs)."""

import numpy as np
from numpy.typing import NDArray

__version__: str

class Humanoid:
    """Floating-base kinematics with two hand contact frames and the reduced state."""

    def __init__(
        self,
        urdf: str,
        joint_names: list[str],
        left_hand_link: str,
        left_link_from_frame: NDArray[np.float64],
        right_hand_link: str,
        right_link_from_frame: NDArray[np.float64],
        waist_pitch_joint: str,
        left_arm_joints: list[str],
        right_arm_joints: list[str],
        support_links: list[str] | None = None,
        support_offsets: NDArray[np.float64] | None = None,
    ) -> None: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def link_names(self) -> list[str]: ...
    @property
    def joint_limits(self) -> NDArray[np.float64]: ...
    @property
    def state_len(self) -> int: ...
    @property
    def qpos_len(self) -> int: ...
    @property
    def reduced_joints(self) -> tuple[int, list[int], list[int]]: ...
    def forward_kinematics(self, qpos: NDArray[np.float64], links: list[int] | None = None) -> NDArray[np.float64]: ...
    def hand_poses(self, qpos: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def hand_jacobian(self, qpos: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def state_from_qpos(self, qpos: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def qpos_from_state(self, qpos_ref: NDArray[np.float64], state: NDArray[np.float64]) -> NDArray[np.float64]: ...

class Mesh:
    """Validated triangle mesh with its BVH (parry); see `genhoi.Mesh` for the conventions.

    Point arguments are `(3,)` (scalar results) or `(N, 3)` (array results); `pose` is an
    optional 4×4 `world_from_mesh`; `max_distance` in m (inf allowed).
    """

    def __new__(cls, vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> Mesh: ...
    @property
    def vertices(self) -> NDArray[np.float64]: ...
    @property
    def faces(self) -> NDArray[np.int64]: ...
    @property
    def degenerate_faces(self) -> NDArray[np.int64]: ...
    @property
    def topology(self) -> str: ...
    @property
    def winding(self) -> str: ...
    @property
    def is_closed(self) -> bool: ...
    @property
    def bounds(self) -> NDArray[np.float64]: ...
    def closest(
        self, points: NDArray[np.float64], pose: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | float, NDArray[np.int64] | int, NDArray[np.bool_] | bool]: ...
    def cast(
        self,
        origins: NDArray[np.float64],
        directions: NDArray[np.float64],
        max_distance: float = ...,
        pose: NDArray[np.float64] | None = None,
        selection: str = "first",
    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | float, NDArray[np.int64] | int, NDArray[np.bool_] | bool]: ...
    def ray_all_hits(
        self,
        origin: NDArray[np.float64],
        direction: NDArray[np.float64],
        max_distance: float = ...,
        pose: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]: ...
    def contains(
        self, points: NDArray[np.float64], pose: NDArray[np.float64] | None = None
    ) -> NDArray[np.bool_] | bool: ...
    def signed_distance(
        self, points: NDArray[np.float64], pose: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64] | float: ...

# -- optimize (bounded LM, IK, terminal problem, smoothing, re-targeting) -------------------

#: ``(initial_cost, cost, status name, iterations, evaluations, projected_gradient)`` of a solve
_SolveSummary = tuple[float, float, str, int, int, float]

def solve_ik(
    robot: Humanoid,
    qpos_init: NDArray[np.float64],
    links: list[int],
    link_from_frames: NDArray[np.float64],
    positions: NDArray[np.float64],
    has_position: list[bool],
    rotations: NDArray[np.float64],
    has_rotation: list[bool],
    weights: NDArray[np.float64],
    dofs: list[str],
    bounds: NDArray[np.float64] | None,
    regularization: float,
    reference: NDArray[np.float64] | None,
    max_iterations: int,
    gradient_tolerance: float,
    step_tolerance: float,
    cost_tolerance: float,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    _SolveSummary,
    NDArray[np.float64],
    NDArray[np.float64],
    list[tuple[int, str]],
]: ...

_TerminalOutput = tuple[
    tuple[NDArray[np.float64], NDArray[np.float64]],
    _SolveSummary,
    tuple[list[float], list[float]],
    list[tuple[int, str]],
    str,
    NDArray[np.float64],
    tuple[tuple[float, float, float], float | None],
]

class TerminalParams:
    """The core's terminal params; fields by name (see ``genhoi.TerminalParams``), defaults the core's."""

    def __init__(self, **fields: float | int | str) -> None: ...
    def fields(self) -> dict[str, float | int | str]: ...

def solve_terminal(
    robot: Humanoid, qpos_ref: NDArray[np.float64], targets: NDArray[np.float64], params: TerminalParams
) -> _TerminalOutput: ...
def smooth_tail(
    robot: Humanoid,
    qpos_traj: NDArray[np.float64],
    key_frame: int,
    qpos_opt: NDArray[np.float64],
    window: int,
    params: TerminalParams,
    root_path: str,
) -> NDArray[np.float64]: ...
def retarget(
    robot: Humanoid,
    qpos_traj: NDArray[np.float64],
    key_frame: int,
    object_from_hands: NDArray[np.float64],
    world_from_objects: NDArray[np.float64],
    params: TerminalParams,
    window: int,
    root_path: str,
) -> tuple[NDArray[np.float64], list[_TerminalOutput]]: ...
def resolve_from_state(
    robot: Humanoid,
    reference_qpos: NDArray[np.float64],
    key_frame: int,
    now_frame: float,
    measured_qpos: NDArray[np.float64],
    targets: NDArray[np.float64],
    params: TerminalParams,
    fps: float,
    blend_s: float,
    post_contact: str,
) -> tuple[NDArray[np.float64], int, int, _TerminalOutput, tuple[float, float, float]]: ...
def contact_locked_reference(
    robot: Humanoid,
    qpos: NDArray[np.float64],
    key_frame: int,
    targets: NDArray[np.float64],
    object_path: NDArray[np.float64] | None,
    params: TerminalParams,
    position_weight: float,
    rotation_weight: float,
    regularization: float,
    max_iterations: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
def contact_lock_defaults() -> dict[str, float | int]: ...

# -- balance (centre of mass, support polygon) ------------------------------------------------

def center_of_mass(
    robot: Humanoid, qpos: NDArray[np.float64], object_mass: float, dofs: list[str] | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
def support_polygon(robot: Humanoid, qpos: NDArray[np.float64]) -> NDArray[np.float64]: ...
def support_distance(robot: Humanoid, qpos: NDArray[np.float64], object_mass: float) -> float: ...

# -- stance QP assembly and batched rotation errors -------------------------------------------

class InverseDynamicsQpLayout:
    """Sizes and constants of the stance inverse-dynamics QP (see genhoi.tracking.whole_body.qp)."""

    def __init__(
        self,
        nv: int,
        contact_points: int,
        constraint_rows: int,
        directed_forces: int,
        friction: float,
        min_normal_force: float,
        force_regularization: float,
        slack_weight: float,
    ) -> None: ...
    @property
    def variables(self) -> int: ...
    @property
    def equality_rows(self) -> int: ...
    @property
    def inequality_rows(self) -> int: ...
    def assemble(
        self,
        mass: NDArray[np.float64],
        bias: NDArray[np.float64],
        contact_jacobian: NDArray[np.float64],
        constraint_matrix: NDArray[np.float64],
        constraint_target: NDArray[np.float64],
        task_matrix: NDArray[np.float64],
        task_target: NDArray[np.float64],
        task_weight: NDArray[np.float64],
        diagonal_weight: NDArray[np.float64],
        diagonal_target: NDArray[np.float64],
        torque_low: NDArray[np.float64],
        torque_high: NDArray[np.float64],
        directed_jacobian: NDArray[np.float64],
        directed_target: NDArray[np.float64],
        directed_weight: NDArray[np.float64],
        directed_low: NDArray[np.float64],
        directed_high: NDArray[np.float64],
        h: NDArray[np.float64],
        g: NDArray[np.float64],
        a: NDArray[np.float64],
        b: NDArray[np.float64],
        c: NDArray[np.float64],
        l: NDArray[np.float64],
        u: NDArray[np.float64],
    ) -> None: ...

def rotation_errors(targets: NDArray[np.float64], currents: NDArray[np.float64]) -> NDArray[np.float64]: ...

class StanceRows:
    """The stance controller's fixed indices, foot corners and gains; compute writes one step's
    QP rows (genhoi_core::stance_rows; see genhoi.tracking.whole_body.stance)."""

    def __init__(
        self,
        columns: list[int],
        total_dofs: int,
        joint_qpos: list[int],
        foot_bodies: list[int],
        hand_sites: list[int],
        root_body: int,
        corners: list[list[float]],
        robot_mass: float,
        foot_kp: float,
        foot_kd: float,
        com_kp: float,
        com_kd: float,
        pelvis_kp: float,
        pelvis_kd: float,
        hand_kp: float,
        hand_orientation_kp: float,
        hand_kd: float,
        hand_orientation_kd: float,
        hand_velocity_cap: float,
        hand_angular_velocity_cap: float,
        posture_kp: float,
        posture_kd: float,
        timestep: float,
    ) -> None: ...
    @staticmethod
    def jacobian_rows() -> int: ...
    def compute(
        self,
        mass: NDArray[np.float64],
        bias: NDArray[np.float64],
        passive: NDArray[np.float64],
        qpos: NDArray[np.float64],
        qvel: NDArray[np.float64],
        body_position: NDArray[np.float64],
        body_rotation: NDArray[np.float64],
        site_position: NDArray[np.float64],
        site_rotation: NDArray[np.float64],
        subtree_com: NDArray[np.float64],
        jacobians: NDArray[np.float64],
        foot_position: NDArray[np.float64],
        foot_rotation: NDArray[np.float64],
        support_center: NDArray[np.float64],
        target_qpos: NDArray[np.float64],
        target_qvel: NDArray[np.float64],
        hand_targets: NDArray[np.float64] | None,
        previous_hand_targets: NDArray[np.float64] | None,
        hand_force: NDArray[np.float64],
        hand_moment: NDArray[np.float64],
        normals: NDArray[np.float64],
        directed: str,
        carried_kg: float,
        out_mass: NDArray[np.float64],
        out_bias: NDArray[np.float64],
        contact_jacobian: NDArray[np.float64],
        constraint: NDArray[np.float64],
        constraint_target: NDArray[np.float64],
        task_matrix: NDArray[np.float64],
        task_target: NDArray[np.float64],
        diagonal_target: NDArray[np.float64],
        directed_jacobian: NDArray[np.float64],
        com_error: NDArray[np.float64],
    ) -> int: ...
