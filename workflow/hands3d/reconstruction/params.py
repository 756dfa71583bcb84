"""The settings of the reconstruction: one dataclass per config section, and the bundle the steps receive."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Mapping

from hands3d.geometry.triangulation import LOSSES
from hands3d.settings import Settings

#: Levenberg-Marquardt iterations of the whole-hand fits (bones, mono, bone restoration)
HAND_ITERATIONS = 30
#: the config sections the reconstruction is set up from
SECTIONS = ("triangulation", "filtering", "bones", "mono", "interpolation", "smoothing", "sides")


def _positive(value: float) -> bool:
    return value > 0


def _at_least_one(value: int) -> bool:
    return value >= 1


@dataclass(frozen=True)
class TriangulationParams(Settings, section="triangulation"):
    """Config section `triangulation`."""

    refine: bool = True
    loss: str = "soft_l1"
    loss_scale_px: float = 4.0
    max_iterations: int = 15
    exclude_worst_view_px: float | None = None

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise ValueError(f"triangulation.loss must be one of {LOSSES}, got {self.loss!r}")


@dataclass(frozen=True)
class FilterParams(Settings, section="filtering"):
    """Config section `filtering`. Lengths are in the calibration's world units (mm)."""

    min_confidence: float = 0.5  # a view whose detection score is lower is not used
    max_reprojection_error_px: float | None = 30.0  # a point with a larger error is dropped
    require_complete: bool = True  # keep a hand-frame only if all 21 landmarks survive
    max_bone_length: float | None = 120.0  # a hand-frame with a longer bone is implausible
    max_hand_span: float | None = 280.0  # ... or wider than this between any two landmarks
    # noise (px, per image axis) of a 2D landmark, propagated through the triangulation to depth_sigma_mm;
    # MediaPipe's 2D error on a rendered session is about 8 px per axis (README "Measured")
    landmark_sigma_px: float = 9.0
    max_depth_sigma_mm: float | None = None  # a landmark stated less certain along its ray is dropped; None: off

    def __post_init__(self) -> None:
        self._check("landmark_sigma_px", _positive, "> 0")
        self._check("max_depth_sigma_mm", _positive, "> 0", optional=True)


@dataclass(frozen=True)
class BoneParams(Settings, section="bones"):
    """Config section `bones`: constant bone lengths per track, a soft constraint of the refinement."""

    enabled: bool = True
    sigma_mm: float = 1.5  # residual scale of a bone-length term (mm); smaller holds the lengths tighter
    best_fraction: float = 0.5  # share of a track's stereo hand-frames, lowest reprojection error first
    min_stereo_frames: int = 5  # a track with fewer stereo hand-frames gets no lengths (and no mono rows)

    def __post_init__(self) -> None:
        self._check("sigma_mm", _positive, "> 0")
        self._check("best_fraction", lambda v: 0 < v <= 1, "in (0, 1]")
        self._check("min_stereo_frames", _at_least_one, ">= 1")


@dataclass(frozen=True)
class MonoParams(Settings, section="mono"):
    """Config section `mono`: hands tracked in one view, solved with the track's stereo knowledge."""

    enabled: bool = True
    max_frames_from_stereo: int = 5  # a one-view hand-frame further from its track's stereo frames is dropped
    prior_sigma_mm: float = 3.0  # uncertainty of the hand's position predicted from a stereo frame next to it ...
    prior_sigma_growth_mm: float = 8.0  # ... growing by this much per frame of distance
    max_prior_sigmas: float | None = 1.5  # drop a fit whose hand moved further from its prediction (in prior
    # sigmas); None: keep every fit
    shape_sigma_mm: float | None = 25.0  # MediaPipe world-landmark bone directions; None: not used
    from_failed_stereo: bool = True  # also hand-frames seen by two views whose stereo result failed the filters
    # the measured error of a one-view landmark along its ray (depth_sigma_mm): this much next to a stereo
    # frame, growing by depth_sigma_growth_mm per frame of distance from the track's nearest one
    depth_sigma_mm: float = 8.0
    depth_sigma_growth_mm: float = 5.0
    # one-view hand-frames further than max_frames_from_stereo from stereo (or in a track never seen in stereo):
    # depth from the hand's size (hands3d.reconstruction.mono_size); off (default): dropped
    from_size: bool = False
    # relative uncertainty of the hand's size by where its lengths come from: the track's own stereo frames, the
    # same person's other hand, the session's other hands, MediaPipe's world landmarks (README "One-view hands")
    size_sigma_track: float = 0.07
    size_sigma_person: float = 0.13
    size_sigma_session: float = 0.3
    size_sigma_mediapipe: float = 0.4
    # one-view hand-frames the stereo prediction did not place, however far from stereo, whose person's body
    # another camera sees (persons first): the depth also from the body's wrist in those views, triangulated with
    # the hand's wrist (hands3d.reconstruction.body_wrists), combined with the size's by their uncertainties
    from_body: bool = True
    body_wrist_sigma_px: float = 15.0  # noise of a body's wrist as a hand's wrist (measured, real footage)
    body_wrist_gate_px: float | None = 20.0  # a wrist triangulation reprojecting worse is not used; None: all

    def __post_init__(self) -> None:
        self._check("max_frames_from_stereo", _at_least_one, ">= 1")
        for source in ("track", "person", "session", "mediapipe"):
            self._check(f"size_sigma_{source}", _positive, "> 0")
        self._check("body_wrist_sigma_px", _positive, "> 0")
        self._check("body_wrist_gate_px", _positive, "> 0", optional=True)
        if not self.prior_sigma_mm > 0 or self.prior_sigma_growth_mm < 0:
            raise ValueError("mono.prior_sigma_mm must be > 0 and mono.prior_sigma_growth_mm >= 0, got "
                             f"{self.prior_sigma_mm}, {self.prior_sigma_growth_mm}")
        self._check("max_prior_sigmas", _positive, "> 0", optional=True)
        self._check("shape_sigma_mm", _positive, "> 0", optional=True)
        if not self.depth_sigma_mm > 0 or self.depth_sigma_growth_mm < 0:
            raise ValueError("mono.depth_sigma_mm must be > 0 and mono.depth_sigma_growth_mm >= 0, got "
                             f"{self.depth_sigma_mm}, {self.depth_sigma_growth_mm}")


@dataclass(frozen=True)
class InterpolationParams(Settings, section="interpolation"):
    """Config section `interpolation`: short gaps of a track filled between two reconstructed frames."""

    enabled: bool = True
    max_gap_frames: int = 5  # longest run of missing frames that is filled
    # a gap is filled only if the hand's velocity (mm/frame) into and out of it differs from the straight line
    # through it by no more than this; None: no check
    max_speed_change_mm: float | None = 15.0
    # a filled hand must project within this median distance (px) of the track's own detections in that frame,
    # where it has any (seen but not reconstructed); None: no check
    max_detection_distance_px: float | None = 40.0
    # fill a gap next to a one-view (mono) hand-frame too; off: only between two stereo hand-frames, whose depth
    # was observed (a mono hand's depth error, tens of mm, would run through the whole gap)
    mono_endpoints: bool = False
    # depth_sigma_mm of a filled landmark: its endpoints' interpolated, combined with this much per frame of
    # distance from the nearer endpoint (the hand's motion in the gap is not observed)
    depth_sigma_growth_mm: float = 5.0

    def __post_init__(self) -> None:
        self._check("max_gap_frames", _at_least_one, ">= 1 (interpolation.enabled: false fills no gap)")
        self._check("max_detection_distance_px", _positive, "> 0", optional=True)
        self._check("max_speed_change_mm", _positive, "> 0", optional=True)
        self._check("depth_sigma_growth_mm", lambda v: v >= 0, ">= 0")


@dataclass(frozen=True)
class SmoothingParams(Settings, section="smoothing"):
    """Config section `smoothing`. Lengths in the calibration's world units (mm)."""

    enabled: bool = True
    acceleration_sigma_mm: float = 3.0  # expected |x_{t-1} - 2 x_t + x_{t+1}| of a landmark, mm/frame^2
    stereo_sigma_mm: float = 5.0  # noise of a stereo landmark
    mono_lateral_sigma_mm: float = 5.0  # noise of a one-view landmark across its camera ray ...
    mono_depth_sigma_mm: float = 50.0  # ... and along it

    def __post_init__(self) -> None:
        for name in ("acceleration_sigma_mm", "stereo_sigma_mm", "mono_lateral_sigma_mm", "mono_depth_sigma_mm"):
            self._check(name, _positive, "> 0")


@dataclass(frozen=True)
class SideParams(Settings, section="sides"):
    """Config section `sides`: each track's side decided again from its final 3D hands
    (:mod:`hands3d.reconstruction.sides`)."""

    enabled: bool = True
    evidence_scale: float = 0.15  # chirality giving one full vote for one stereo hand-frame
    min_evidence: float = 3.0  # votes for the other side a track needs to be relabelled
    max_overlap: float = 0.1  # share of frames two tracks of one person may have in common on one side

    def __post_init__(self) -> None:
        self._check("evidence_scale", _positive, "> 0")
        self._check("min_evidence", lambda v: v >= 0, ">= 0")
        self._check("max_overlap", lambda v: 0 <= v <= 1, "in [0, 1]")


@dataclass(frozen=True)
class ReconstructionParams:
    """Every setting of the reconstruction, one config section each (defaults: the full reconstruction)."""

    triangulation: TriangulationParams = field(default_factory=TriangulationParams)
    filtering: FilterParams = field(default_factory=FilterParams)
    bones: BoneParams = field(default_factory=BoneParams)
    mono: MonoParams = field(default_factory=MonoParams)
    interpolation: InterpolationParams = field(default_factory=InterpolationParams)
    smoothing: SmoothingParams = field(default_factory=SmoothingParams)
    sides: SideParams = field(default_factory=SideParams)

    @classmethod
    def from_sections(cls, sections: Mapping[str, Mapping[str, Any] | None]) -> "ReconstructionParams":
        """From the config sections (SECTIONS; a missing one takes its defaults)."""
        unknown = sorted(set(sections) - set(SECTIONS))
        if unknown:
            raise ValueError(f"reconstruction: unknown config section(s) {unknown}; known: {list(SECTIONS)}")
        return cls(**{name: field_type.from_dict(sections.get(name)) for name, field_type in _SECTION_TYPES.items()})

    @classmethod
    def stereo_only(cls, triangulation: TriangulationParams = TriangulationParams(),
                    filtering: FilterParams = FilterParams()) -> "ReconstructionParams":
        """Triangulation and filters only: every other step switched off."""
        return cls(triangulation, filtering, BoneParams(enabled=False), MonoParams(enabled=False),
                   InterpolationParams(enabled=False), SmoothingParams(enabled=False))

    def with_steps(self, *steps: str) -> "ReconstructionParams":
        """These settings with exactly the named optional steps (bones, mono, interpolation, smoothing) on."""
        unknown = sorted(set(steps) - set(OPTIONAL_STEPS))
        if unknown:
            raise ValueError(f"reconstruction: unknown step(s) {unknown}; optional steps: {list(OPTIONAL_STEPS)}")
        return replace(self, **{name: replace(getattr(self, name), enabled=name in steps) for name in OPTIONAL_STEPS})

    def enabled(self, section: str) -> bool:
        return bool(getattr(getattr(self, section), "enabled", True))

    def to_sections(self) -> dict[str, dict[str, Any]]:
        return {name: getattr(self, name).to_dict() for name in SECTIONS}

    @property
    def hand_fit(self) -> dict[str, Any]:
        """Keyword settings of :func:`hands3d.reconstruction.handfit.fit_hands` shared by every step."""
        return dict(loss=self.triangulation.loss, loss_scale_px=self.triangulation.loss_scale_px,
                    bone_sigma_mm=self.bones.sigma_mm, max_iterations=HAND_ITERATIONS)


_SECTION_TYPES = {"triangulation": TriangulationParams, "filtering": FilterParams, "bones": BoneParams,
                  "mono": MonoParams, "interpolation": InterpolationParams, "smoothing": SmoothingParams,
                  "sides": SideParams}
#: the steps that can be switched off
OPTIONAL_STEPS = ("bones", "mono", "interpolation", "smoothing")
