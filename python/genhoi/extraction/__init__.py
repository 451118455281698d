"""Contact-aware geometric constraint extraction (paper Sec. III-B, Fig. 7): video → :class:`Constraints`.

Stages, each a pluggable backend:

1. **key frame** (:mod:`genhoi.perception.keyframe`): the earliest sampled frame where both hands hold the object;
2. **metric depth** (:mod:`genhoi.perception.depth`): relative inverse depth of the key frame, its scale and shift
   fitted on the object's pixels, whose true depth comes from the digital twin (:class:`DigitalTwin`: the object
   mesh ray-cast at its known pose through the known camera);
3. **hand keypoints** (:mod:`genhoi.perception.hands`) on the key frame and its ``±keypoint_frames`` neighbours; each
   hand's point at the key frame is a confidence-weighted local linear fit over those frames (the hands
   hardly move around contact; this averages detector noise without lagging a moving hand);
4. **lift**: the keypoint's metric depth is the median over a ``(2r+1)²`` window (over the hand-mask pixels
   in the window when there are enough of them, so background and object pixels at the hand's border do not
   leak in), back-projected along the camera ray → the **coarse** contact (world);
5. **visibility** from the colour inside the hand mask (:func:`genhoi.perception.visibility.hand_visibility`), made
   robust with what the twin knows: a pixel counts as the hand only if its metric depth is consistent with a hand
   touching the object (the robot's own body shares the hand's grey and hides it at azimuths near 180°), and a
   mask covering less than a quarter of the palm's expected image area is a hidden hand's sliver. An empty mask
   means the hand is hidden (:class:`EmptyMaskPolicy`; or a disc of ``disc_radius_px`` around the keypoint is
   judged by colour);
6. **refine** on the object mesh (:class:`RefinementMode`). Default ``SURFACE_SEARCH``
   (:meth:`ContactRefiner.surface_candidates`): every crossing with the mesh of the camera rays near the
   keypoint is scored by its reprojection error, by how well its normal opposes the palm's facing direction
   (from ``R*``), by its depth against the hand's (visible) or the occluder's (hidden: behind it, and not on
   surface the image shows bare), and both hands are chosen together so that their offset matches the palms'
   in the recovered motion. ``PAPER``: the paper's rules (:func:`genhoi.perception.contacts.refine_contact`): nearest
   surface point if the hand is visible; if it is occluded, where the camera ray through the keypoint leaves
   the object — the paper's last hit, or (identical on convex objects) the exit of the first solid part it
   crosses (:class:`OccludedHit`);
7. **orientation** ``R*`` from the recovered trajectory at the key frame (``robot.hand_poses``), as the paper
   keeps it.

``contact_detection=False`` skips 6 and uses the coarse points as targets (the paper's "W/o Cont. Det.").
The object has not moved before contact, so its initial (digital-twin) pose is its pose at the key frame.

Modules, one job each: :mod:`.records` (``constraints.json``), :mod:`.twin` (:class:`DigitalTwin`),
:mod:`.config` (:class:`ExtractionConfig`), :mod:`.lift` (steps 4–5), :mod:`.refine` (step 6),
:mod:`.extractor` (:class:`ConstraintExtractor`), :mod:`.diagnostics` (``contacts.png``).
"""

from ..perception.contacts import RefinementRule
from .config import G1_PALM_AXES, EmptyMaskPolicy, ExtractionConfig, OccludedHit, RefinementMode
from .diagnostics import contacts_image, write_outputs
from .extractor import ConstraintExtractor, Extraction
from .lift import G1_WRIST_RGB, HandLift, fit_keypoint_track, hand_colour_visibility, lift_keypoint
from .records import CONSTRAINTS_FILE, FORMAT_VERSION, HANDS, Constraints, HandConstraint
from .refine import ContactRefiner
from .twin import DigitalTwin, render_object_depth

__all__ = [
    "CONSTRAINTS_FILE",
    "FORMAT_VERSION",
    "HANDS",
    "HandConstraint",
    "Constraints",
    "DigitalTwin",
    "render_object_depth",
    "EmptyMaskPolicy",
    "ExtractionConfig",
    "OccludedHit",
    "RefinementMode",
    "G1_PALM_AXES",
    "lift_keypoint",
    "hand_colour_visibility",
    "HandLift",
    "G1_WRIST_RGB",
    "fit_keypoint_track",
    "Extraction",
    "ConstraintExtractor",
    "ContactRefiner",
    "contacts_image",
    "write_outputs",
    "RefinementRule",
]
