"""Named configuration values (the types are in :mod:`genhoi.config`): one :class:`~genhoi.registry.Registry` of
run presets, ``genhoi run --preset NAME``.

- ``offline`` (default): the offline backends (demonstrator, recovery emulator, ``offline`` key frame, ``sim``
  depth and hands) with :data:`EMULATOR_TUNED_EXTRACTION`.
- ``paper``: the paper's rules where genhoi extends them — contacts refined by the paper's rules (nearest
  surface point / the camera ray's last hit, :data:`PAPER_EXTRACTION`), the paper's offset blend of the root
  in the tail smoothing and the paper's terminal problem (no static-balance term, :class:`TerminalParams`'
  defaults; the default run adds it, :data:`~genhoi.optimize.PIPELINE_TERMINAL_PARAMS`).

Values tuned on the emulators are named here rather than left as bare numbers in the real stages' code.
"""

from __future__ import annotations

from .config import RunConfig
from .extraction.config import ExtractionConfig, OccludedHit, RefinementMode
from .optimize import RootPath, TerminalParams
from .registry import Registry

#: Extraction parameters tuned on the offline emulators (``sim`` depth and hands, on the demonstrator's videos):
#: ``keypoint_sigma_px`` (the hand emulator's 4 px σ over the fitted frames), ``visible_depth_offset_m`` and
#: ``depth_sigma_m`` (measured on 20 visible hands with the depth emulator), ``hand_depth_offset_m``,
#: ``mask_depth_percentile``, ``contact_band_m`` and ``min_visible_fraction``. They are
#: :class:`~genhoi.extraction.config.ExtractionConfig`'s defaults.
EMULATOR_TUNED_EXTRACTION = ExtractionConfig()

#: The paper's refinement rules (Sec. III-B): nearest surface point if visible, last ray hit if occluded.
PAPER_EXTRACTION = ExtractionConfig(refinement=RefinementMode.PAPER, occluded_hit=OccludedHit.LAST_HIT)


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


__all__ = ["EMULATOR_TUNED_EXTRACTION", "PAPER_EXTRACTION", "PRESETS", "get_preset"]
