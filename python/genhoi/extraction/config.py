"""Parameters of the lift-and-refine stage (:class:`ExtractionConfig`) and its policy enums."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from ..errors import InvalidInputError
from ..robot import G1_PALM_AXES
from ..perception.depth import FitMethod
from ..validation import require_non_negative_fields, require_optional_non_negative, require_positive


class EmptyMaskPolicy(enum.Enum):
    """What to do when a detected hand mask has too few pixels (the hand is hidden)."""

    #: the hand is hidden: the detector segments the hand's visible pixels (e.g. the ``sim`` emulator, or a
    #: segmenter prompted with the keypoint) and found (almost) none
    OCCLUDED = "occluded"
    #: judge visibility on a disc around the keypoint (paper: colour region), for detectors whose masks are
    #: unreliable; only the hand's own colour counts there (the robot body shares the wrist's)
    KEYPOINT_DISC = "keypoint_disc"
    ERROR = "error"  #: raise :class:`~genhoi.errors.HandDetectionError`


class OccludedHit(enum.Enum):
    """Which intersection of the camera ray an occluded hand's contact is."""

    LAST_HIT = "last_hit"  #: the paper's rule: where the ray finally leaves the object
    FIRST_EXIT = "first_exit"  #: where it leaves the first solid part it enters (the same for convex objects;
    #: for a chair or table, the back of the part that hides the hand rather than a leg farther on)


class RefinementMode(enum.Enum):
    """How a hand's 2D keypoint (and depth) becomes a contact point on the object mesh."""

    #: the paper's rules: nearest surface point to the coarse point if visible, the camera ray's last hit (or
    #: first exit, :class:`OccludedHit`) if occluded, with the safeguards of :class:`ExtractionConfig`
    PAPER = "paper"
    #: the most probable surface points near the keypoints' camera rays
    #: (:meth:`ConstraintExtractor.surface_candidates`): every crossing of the rays through the pixels within
    #: ``search_radius_px`` of the keypoint with the mesh is scored by its reprojection error, by how well its
    #: outward normal opposes the palm's facing direction (``R*`` from the recovered trajectory) and by its depth
    #: against the hand's measured depth (visible) or the occluder's (the hand lies behind what hides it); the
    #: two hands are chosen together, their offset matching the palms' in the recovered trajectory
    SURFACE_SEARCH = "surface_search"


@dataclass(frozen=True)
class ExtractionConfig:
    """Parameters of the lift-and-refine stage.

    Attributes:
        depth_window_px: half size ``r`` of the depth median window (px): ``(2r+1)²`` pixels.
        min_mask_window_pixels: hand-mask pixels needed in the window to take the depth over them only.
        mask_depth_percentile: percentile of the hand-mask pixels' depths taken as the hand's depth: below the
            median because a thin hand region seen past the object is smeared toward the farther background.
        keypoint_frames: neighbours on each side of the key frame whose detections are fitted (0: key only).
        min_mask_pixels: a hand mask with fewer pixels counts as empty (see ``empty_mask``).
        empty_mask: :class:`EmptyMaskPolicy`.
        disc_radius_px: radius of the keypoint disc for the visibility test of an empty mask (px).
        visibility_radius_px: the colour test looks at the hand mask within this radius of the keypoint (the
            palm itself, not a finger or wrist that peeks out beside an occluder); if fewer than
            ``min_mask_window_pixels`` mask pixels lie there, at the disc of ``disc_radius_px`` instead, where
            only the first (the hand's own) colour of ``DigitalTwin.hand_rgb`` counts — the others (the wrist's
            silver) are also the robot body's, which often hides a hand at azimuths near 180°.
        hand_depth_offset_m: the keypoint marks the palm centre, the depth map sees the hand's surface in
            front of it: this much is added to the measured depth of a visible hand (m).
        snap_radius_px: an occluded hand whose camera ray misses the object (it sits just beyond the
            silhouette's edge) is ray-cast through the nearest silhouette pixel if it lies within this radius.
        max_contact_gap_m: a hand judged visible whose coarse point is farther than this from the object has
            a wrong depth (a thin hand region smeared with what lies beside it, or something in front of it,
            e.g. the robot's own body at azimuths near 180°); its contact is then the object point closest to
            the keypoint's camera ray within ±``ray_search_m`` of the measured distance, each metre away from
            that distance costing ``ray_depth_weight`` metres of gap.
        occluded_hit: :class:`OccludedHit`. Default ``FIRST_EXIT``: the same point as the paper's last hit on
            convex objects (box, cylinder); on the demonstrator's table (hands under the top) the last hit lands
            on a leg or the far edge (35 cm off) while the first exit is the top's underside (4 cm).
        fit_method: scale/shift estimator of the depth fit.
        min_object_pixels: fewer visible object pixels → :class:`~genhoi.errors.DepthFitError`.
        contact_band_m: depth test of the visibility decision (None: colour only): at the key frame the hand
            touches the object, so a pixel counts as the hand only if its metric depth is at most this much in
            front of the nearest object depth of the twin within ``object_radius_px`` of the keypoint (the
            robot's own body, which often hides a hand at azimuths near 180° and shares its dark grey, lies
            20–30 cm in front of the object; the hand's back at most its thickness).
        object_radius_px: see ``contact_band_m``.
        min_visible_fraction: a hand mask is judged visible only if it covers at least this fraction of the
            hand's expected image area ``hand_area_m2 · fx · fy / z²`` (``z``: the object's twin depth near the
            keypoint): a sliver of a hidden hand has a depth smeared with its occluder's (0 disables the test;
            not applied to the guessed disc of an empty mask).
        hand_area_m2: the hand's projected area (m²; the G1 rubber hand is about 13 × 6.5 cm).
        refinement: :class:`RefinementMode`; default ``SURFACE_SEARCH``, ``PAPER`` gives the paper's rules.
        keypoint_sigma_px: the fitted keypoint's standard error (px) in the surface search (the emulated
            detector's 4 px per frame over the ``2·keypoint_frames + 1`` fitted frames: about 1.6 px RMS).
        search_radius_px: rays are cast through every pixel within this radius of the keypoint.
        palm_weight: cost of a surface point whose normal points along the palm instead of against it (the
            cost is ``palm_weight · (1 + f·n) / 2``; reprojection costs ``(e / keypoint_sigma_px)²``).
        palm_axes: palm facing direction in each hand's contact frame (left, right); default the G1's.
        visible_depth_offset_m: how far behind the hand mask's depth (its ``mask_depth_percentile``) the contact
            lies: the camera sees the hand's back or side, in front of the palm (the G1 rubber hand is 6.7 cm
            thick). Measured on 20 visible hands of the demonstrator videos with the ``sim`` depth emulator:
            mean 5.0 cm, standard deviation 2.1 cm, no clear dependence on the viewing direction.
        depth_sigma_m: standard deviation of the depth term (that scatter, plus the depth fit's).
        smeared_depth_sigma_m: the depth term's standard deviation for a visible hand whose mask keeps fewer than
            ``min_mask_window_pixels`` pixels after a 2 px erosion (:func:`~genhoi.extraction.lift.mask_interior`):
            a sliver of a hand beside its occluder or past the object's edge, every pixel of which a monocular
            network smears with its neighbours' depth (m; None: ``depth_sigma_m`` for every hand). Measured with
            the ``sim`` depth emulator (1 px edge blur): 22–33 px slivers of a hand on the cylinder's side next to
            the robot's nearer arm (camera azimuth 180°: the sliver read 6–7 cm in front of the hand; 150° at
            2 m) put the contact 7–14 cm off along the surface, which the camera rays cross at a grazing angle;
            with this σ the palm's facing and the keypoint place it (1–4 cm). A mask with 1 to
            ``min_mask_window_pixels − 1`` such inner pixels (a narrow hand, e.g. seen edge-on on a face seen
            obliquely) takes its depth from them instead, with ``depth_sigma_m`` widened by their count
            (:func:`~genhoi.extraction.lift.sliver_depth`). Used by the surface search only.
        occluder_tolerance_m: an occluded hand's surface may lie this much in front of its occluder's depth.
        bare_surface_weight: cost of a hidden hand's candidate on object surface the image shows bare.
        span_sigma_m: the two contacts are chosen together, their offset expected to match the palms' offset in
            the recovered trajectory within this standard deviation (m; None: each hand alone).
        robot_margin_px: the robot's silhouette, rendered in the twin at the recovered key-frame pose and dilated
            by this many pixels (the recovered root's error), is left out of the depth scale fit (None: the
            whole object silhouette is fitted, occluders left to RANSAC).
        floor_ring_px: when the object-only fit is refused (the robot hides too much of the object, or the
            visible part spans too short a depth range), the floor plane ``z = 0`` seen within this many pixels
            of the object's silhouette (minus the robot's) is fitted with the object (``constraints.json`` says
            so; None: never, the refusal raises).
        surface_spacing_m: besides the crossings of the pixel rays, the surface search takes points spread over
            the mesh this far apart that project within ``search_radius_px`` of the keypoint: a face seen
            edge-on spans a pixel or two, which the rays sample at one or two points along it, so its position
            along the face comes from the depth and palm terms, not the keypoint's (None: rays only).
        hidden_anchor_sigma_m: both hands hidden: each candidate's depth along the optical axis is expected at
            the recovered palm's, corrected by the recovered robot's measured depth error, within this standard
            deviation (m; None: no such term).
        hidden_anchor_band_m: that depth error is the densest ``2 × hidden_anchor_band_m`` wide cluster of the
            differences "metric depth − recovered robot's rendered depth" over the recovered robot's silhouette
            (the pixels that show the robot itself agree on one value; those where a drifted recovery's
            silhouette falls on the floor or the object behind it scatter over metres), searched within
            ±``hidden_anchor_max_shift_m`` (m; a monocular recovery's depth error: the offline emulator's is
            ≤ 0.35 m).
        hidden_anchor_max_shift_m: see ``hidden_anchor_band_m``.
        hidden_anchor_min_fraction: least fraction of the silhouette's pixels in that cluster for the depth error
            to count as measured; below it (the recovered silhouette mostly misses the robot in the image) the
            hidden hands get no anchor, and ``constraints.json`` notes why. Measured on the demonstrator's table
            (320×240, both hands hidden): 49–80 % where the recovered root is within ~0.15 m, 31 % and 6 % where
            it drifted (6 %: the old median said +1.44 m and put the contacts 17 and 33 cm off).
    """

    depth_window_px: int = 3
    min_mask_window_pixels: int = 8
    keypoint_frames: int = 5
    min_mask_pixels: int = 15
    empty_mask: EmptyMaskPolicy = EmptyMaskPolicy.OCCLUDED
    disc_radius_px: float = 6.0
    visibility_radius_px: float = 8.0
    hand_depth_offset_m: float = 0.03
    snap_radius_px: float = 20.0
    mask_depth_percentile: float = 25.0
    occluded_hit: OccludedHit = OccludedHit.FIRST_EXIT
    max_contact_gap_m: float = 0.06
    ray_search_m: float = 0.4
    ray_depth_weight: float = 0.1
    fit_method: FitMethod = FitMethod.RANSAC
    min_object_pixels: int = 100
    contact_band_m: float | None = 0.12
    object_radius_px: float = 12.0
    min_visible_fraction: float = 0.25
    hand_area_m2: float = 0.008
    refinement: RefinementMode = RefinementMode.SURFACE_SEARCH
    keypoint_sigma_px: float = 2.0
    search_radius_px: float = 6.0
    palm_weight: float = 8.0
    palm_axes: tuple[tuple[float, float, float], tuple[float, float, float]] = G1_PALM_AXES
    visible_depth_offset_m: float = 0.05
    depth_sigma_m: float = 0.025
    smeared_depth_sigma_m: float | None = 0.2
    occluder_tolerance_m: float = 0.02
    span_sigma_m: float | None = 0.05
    bare_surface_weight: float = 8.0
    robot_margin_px: int | None = 1
    floor_ring_px: int | None = 40
    hidden_anchor_sigma_m: float | None = 0.15
    hidden_anchor_band_m: float = 0.1
    hidden_anchor_max_shift_m: float = 0.5
    hidden_anchor_min_fraction: float = 0.4
    surface_spacing_m: float | None = 0.005

    def __post_init__(self) -> None:
        require_non_negative_fields(self, ("depth_window_px", "keypoint_frames", "search_radius_px"))
        for name in (
            "disc_radius_px",
            "keypoint_sigma_px",
            "depth_sigma_m",
            "hidden_anchor_band_m",
            "hidden_anchor_max_shift_m",
        ):
            require_positive(name, getattr(self, name))
        require_optional_non_negative("robot_margin_px", self.robot_margin_px)
        if self.smeared_depth_sigma_m is not None:
            require_positive("smeared_depth_sigma_m", self.smeared_depth_sigma_m)
        if not 0.0 <= self.hidden_anchor_min_fraction <= 1.0:
            raise InvalidInputError(
                f"hidden_anchor_min_fraction: must be in [0, 1], got {self.hidden_anchor_min_fraction}"
            )
        object.__setattr__(self, "refinement", RefinementMode(self.refinement))


__all__ = ["EmptyMaskPolicy", "OccludedHit", "RefinementMode", "G1_PALM_AXES", "ExtractionConfig"]
