"""Named configuration values (the types are in :mod:`genhoi.config`): one :class:`~genhoi.registry.Registry` of
run presets, ``genhoi run --preset NAME``.

- ``offline`` (default): the offline backends (demonstrator, recovery emulator, ``offline`` key frame, ``sim``
  depth and hands) with :data:`EMULATOR_TUNED_EXTRACTION`.
- ``paper``: the paper's rules where genhoi extends them — contacts refined by the paper's rules (nearest
  surface point / the camera ray's last hit, :data:`PAPER_EXTRACTION`), the paper's offset blend of the root
  in the tail smoothing and the paper's terminal problem (no static-balance term, :class:`TerminalParams`'
  defaults; the default run adds it, :data:`~genhoi.optimize.PIPELINE_TERMINAL_PARAMS`).

The terminal problem of a run that gives none (``RunConfig.optimization`` ``None``, the default) is its task's
(:data:`TASK_TERMINAL_PARAMS`, resolved by :func:`genhoi.pipeline.terminal_params`).

Values tuned on the emulators are named here rather than left as bare numbers in the real stages' code.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .config import RunConfig, TaskName, as_member
from .extraction.config import ExtractionConfig, OccludedHit, RefinementMode
from .optimize import PIPELINE_TERMINAL_PARAMS, RootPath, TerminalParams
from .registry import Registry

if TYPE_CHECKING:
    from .tracking.whole_body.resolve_pin import ResolvePin

#: Extraction parameters tuned on the offline emulators (``sim`` depth and hands, on the demonstrator's videos):
#: ``keypoint_sigma_px`` (the hand emulator's 4 px σ over the fitted frames), ``visible_depth_offset_m`` and
#: ``depth_sigma_m`` (measured on 20 visible hands with the depth emulator), ``hand_depth_offset_m``,
#: ``mask_depth_percentile``, ``contact_band_m`` and ``min_visible_fraction``. They are
#: :class:`~genhoi.extraction.config.ExtractionConfig`'s defaults.
EMULATOR_TUNED_EXTRACTION = ExtractionConfig()

#: The paper's refinement rules (Sec. III-B): nearest surface point if visible, last ray hit if occluded.
PAPER_EXTRACTION = ExtractionConfig(refinement=RefinementMode.PAPER, occluded_hit=OccludedHit.LAST_HIT)


#: The terminal problem of each task (issue 14) when the run gives none (``RunConfig.optimization`` ``None``), before
#: :func:`genhoi.pipeline.terminal_params` fills the twin's mass into a balance term:
#:
#: - ``lift``: :data:`~genhoi.optimize.PIPELINE_TERMINAL_PARAMS` (the static-balance hinge and the waist pitch
#:   ≥ 0.25 rad, made for the grasp under a table top; Table II's problem);
#: - ``floor-pickup`` and ``carry``: the paper's problem (:class:`TerminalParams`' defaults). The pipeline carries
#:   the key-frame correction through the rest of the motion — for ``carry`` the stand-up, the walk with the box
#:   and the put-down — and the balanced problem's waist bound and forward stance left the box low (0.57 m) and
#:   held by one palm at the switch to the walk. Measured (``genhoi bench --tasks carry --task-seeds 10
#:   --workers 1``, default image size): carry 2/10 (5 falls) with the balanced problem, 6/10 (2 falls) with the
#:   paper's; floor-pickup 7/10 with either.
TASK_TERMINAL_PARAMS: dict[TaskName, TerminalParams] = {
    TaskName.LIFT: PIPELINE_TERMINAL_PARAMS,
    TaskName.FLOOR_PICKUP: TerminalParams(),
    TaskName.CARRY: TerminalParams(),
}


def task_terminal_params(task: TaskName | str) -> TerminalParams:
    """The default terminal problem of ``task`` (:class:`~genhoi.config.TaskName` or its value):
    :data:`TASK_TERMINAL_PARAMS`' entry, its ``object_mass`` 0 (the run's resolver fills the twin's);
    :class:`~genhoi.errors.InvalidInputError` for an unknown task."""
    return TASK_TERMINAL_PARAMS[as_member(TaskName, task, "task")]


#: The handover re-solve's pelvis pin of each task (:class:`~genhoi.tracking.whole_body.resolve_pin.ResolvePin`
#: values; :func:`genhoi.pipeline.controller_options` passes it to ``whole_body`` / ``whole_body_carry``):
#:
#: - ``lift``: ``measured-pelvis`` (the standing pelvis): with the feet pin Table IV's chair (``genhoi bench --objects
#:   chair --seed 1000 --no-table2 --table4-methods full --table4-trials 10``) fell from 10,9,10,10,9 to 10,7,8,4,8
#:   of 10 at 0.5,1,2,2.5,3 m (same walks, shorter or no lifts after the handover); Table II was 59/60 with either;
#: - ``floor-pickup`` and ``carry`` (which starts with a floor pick-up): ``feet`` (the reference key frame's pelvis
#:   relative to its feet, carried onto the measured frozen feet): the standing-pelvis pin moved the deep squat
#:   ~0.14 m toward the box, its centre of mass ~0.11 m ahead of the feet, and the palms closed 5–12 cm short.
#:   Measured (``genhoi bench --tasks … --task-seeds 10``, box at 1.8 m): floor-pickup 7/10 → 9/10 (turned 30°
#:   10/10); carry 6/10 (2 falls, 2 drops) → 8/10 (0 falls, 1 drop).
TASK_RESOLVE_PIN: dict[TaskName, str] = {
    TaskName.LIFT: "measured-pelvis",
    TaskName.FLOOR_PICKUP: "feet",
    TaskName.CARRY: "feet",
}


def task_resolve_pin(task: TaskName | str) -> ResolvePin:
    """The handover re-solve's pelvis pin of ``task`` (a
    :class:`~genhoi.tracking.whole_body.resolve_pin.ResolvePin`, :data:`TASK_RESOLVE_PIN`);
    :class:`~genhoi.errors.InvalidInputError` for an unknown task."""
    from .tracking.whole_body.resolve_pin import ResolvePin

    return ResolvePin(TASK_RESOLVE_PIN[as_member(TaskName, task, "task")])


def offline() -> RunConfig:
    """The default run: offline backends, emulator-tuned extraction."""
    return RunConfig(extraction=EMULATOR_TUNED_EXTRACTION)


def paper() -> RunConfig:
    """The paper's rules: :data:`PAPER_EXTRACTION`, the offset blend of the root, the paper's terminal problem."""
    return RunConfig(extraction=PAPER_EXTRACTION, root_path=RootPath.OFFSET, optimization=TerminalParams())


#: the run presets by name
PRESETS: Registry[RunConfig] = Registry("preset")
PRESETS.register("offline", offline)
PRESETS.register("paper", paper)


def get_preset(name: str) -> RunConfig:
    """The run preset called ``name`` (one of :data:`PRESETS`)."""
    return PRESETS.create(name)


__all__ = [
    "EMULATOR_TUNED_EXTRACTION",
    "PAPER_EXTRACTION",
    "PRESETS",
    "TASK_RESOLVE_PIN",
    "TASK_TERMINAL_PARAMS",
    "get_preset",
    "task_resolve_pin",
    "task_terminal_params",
]
