"""Every threshold of the association (config section `association`)."""

from __future__ import annotations

from dataclasses import dataclass, fields

from hands3d.settings import Settings
from hands3d.skeleton import N_LANDMARKS


@dataclass(frozen=True)
class AssociationParams(Settings, section="association"):
    """Every threshold of the association (config section ``association``). Pixels of the raw images, mm."""

    # cross-view pairing
    cross_view_gate_px: float = 12.0  # max pair cost: median landmark reprojection error + priors
    landmark_gate_px: float = 25.0  # a landmark reprojecting further is inconsistent
    min_landmarks: int = 12  # consistent landmarks a pair needs
    min_palm_mm: float = 40.0  # triangulated wrist-to-MCP median length, plausible range
    max_palm_mm: float = 160.0
    handedness_prior_weight_px: float = 1.0  # cost added when the two views' MediaPipe labels disagree
    two_hands_world_agreement: float | None = 0.2  # a pair whose views' labels differ and whose MediaPipe world
    # landmarks agree less than this looks like two hands: it costs two_hands_penalty_px more and never fills a
    # missing view (None: no such test)
    two_hands_penalty_px: float = 5.0
    conflict_weight: float = 0.5  # weight of the 2D track-conflict term (px per px)
    min_detection_score: float = 0.0  # detections with a lower handedness_score are ignored
    # tracks in 3D
    track_gate_mm: float = 100.0  # median joint distance to a track's prediction, one frame later
    track_gate_growth_mm: float = 5.0  # per missed frame
    track_gate_max_mm: float = 150.0
    gap_penalty_mm: float = 5.0  # per missed frame: a hand prefers the track that saw it last
    slide_penalty: float = 0.5  # cost (mm, or px in 2D) per mm a one-view track slides along its ray
    mono_gate_px: float = 80.0  # median 2D distance to the predicted projection, one frame later
    mono_gate_growth_px: float = 8.0  # per missed frame
    mono_gate_max_px: float = 150.0
    mono_depth_growth_mm: float = 20.0  # unobserved motion along the viewing ray allowed per one-view frame
    mono_depth_max_mm: float = 400.0
    max_gap_frames: int = 15  # frames a track survives without any detection
    min_track_frames: int = 5  # triangulated frames needed to keep a track
    position_smoothing: float = 0.8  # alpha of the alpha-beta filter (1 = trust the measurement)
    velocity_smoothing: float = 0.4  # beta of the alpha-beta filter
    velocity_decay: float = 0.85  # velocity persistence per frame without a detection
    # offline passes
    stitch_max_gap_frames: int = 100  # longest gap bridged between two tracklets of one hand
    stitch_gate_mm: float = 150.0  # centroid distance allowed across a gap ...
    stitch_speed_mm: float = 10.0  # ... plus this per gap frame
    stitch_stereo_gaps: bool = True  # gaps between tracklets counted between their triangulated frames only
    stitch_person_margin_mm: float | None = 100.0  # tracklets whose forearm anchors lie at least this far on the two
    # persons' opposite sides are not stitched (None: off)
    merge_overlapping: bool = True  # merge tracks that overlap in time but agree in 2D (one hand, two tracks)
    merge_min_agreement: float = 0.6  # fraction of each one's detections that must lie on the other's hand
    extend_backward: bool = True  # attach one-view detections before a track's first triangulated frame
    repair_splits: bool = True  # cross-view repair: clear stereo pairs on two tracks are given one (repair.py)
    repair_gate_px: float = 8.0  # a clear pair's median reprojection error at most this ...
    repair_margin_px: float = 3.0  # ... and lower by this than any other pair of either detection
    repair_min_frames: int = 3  # clear pairs a split run needs to be repaired
    ghost_cost_ratio: float = 0.0  # > 0: a hand whose pairs' median error exceeds this times the session's is a
    # ghost and dropped (off by default: at 2 it also drops true hands, README "Scenario benchmark")
    ghost_min_world_agreement: float | None = 0.4  # a hand whose two views' MediaPipe world landmarks agree less
    # (median bone-direction dot product of its pairs) is a ghost of two hands and dropped; None: never
    ghost_min_mixed_labels: float | None = 0.55  # with the world check: a ghost only if also more than this fraction
    # of its pairs have views whose MediaPipe labels differ; None: the world check alone (which also drops true
    # hands: on seeds 1-24 and 1000-1029, 10 ghosts and 141 true hands, world < 0.4 and labels differing in > 55 %
    # of pairs held 6 ghosts and no true hand)
    ghost_opposed_world_agreement: float | None = -0.25  # a hand whose pairs' median world agreement is below this
    # (the two views' bones point apart) and whose median pair cost is at least ghost_opposed_cost_ratio times the
    # session's is a ghost whatever its labels (None: never). On development seeds 9000-12029 it takes 5 of the 8
    # stereo hands at this step made mostly of two true hands' pairs (the labels' rule above takes 2 of the 8, one of
    # them among the 5), and of the others one, whose camera-1 detections are stray fits (seed9003)
    ghost_opposed_cost_ratio: float = 1.8  # ... times the session's median pair cost, for the rule above
    fill_gate_px: float = 25.0  # a hand-frame held by one view gets the other view's free detection when their pair
    # costs at most this and triangulates near the hand (0: never)
    fill_after_one_view: bool = True  # the same once more after the one-view hands are linked and joined
    fill_checks_palm: bool = False  # a filled pair's palm must also lie within min_palm_mm..max_palm_mm (False: the
    # hand's 3D track gate is the fill's test of where the pair puts it)
    fill_two_hands_max_mm: float | None = 20.0  # a pair whose views look like two hands fills when it triangulates
    # within this of the hand's 3D interpolated between its triangulated frames (None: never)
    same_hand_max_overlap: float | None = 0.1  # two stereo hands of one person and side sharing at most this
    # share of their triangulated frames (of the shorter's) are one hand (None: never joined)
    one_view_tracks: bool = True  # detections no stereo track took, linked per camera into hands of their own
    one_view_release_frames: int = 15  # a stereo hand's one-view detections further than this many frames from its
    # triangulated frames are released to the one-view hands (0: never)
    label_release_min_frames: int = 3  # a run of at least this many consecutive one-view frames of one camera on a
    # stereo hand with a confident side is taken off it (0: never) when ...
    label_release_share: float = 0.7  # ... this share of its score-weighted MediaPipe labels say the other side ...
    label_release_min_palms: float = 1.0  # ... and its detections lie at least this many projected palm lengths
    # (median) from the hand's 3D interpolated between its triangulated frames (0: wherever they lie)
    one_view_min_frames: int = 25  # detections such a one-view hand needs
    one_view_pair_min_frames: int = 5  # a one-view hand not joined to a stereo hand whose detections pair
    # consistently (pair cost without the palm's range within cross_view_gate_px) with a stereo hand's other view in
    # at least this many frames, and in most frames where that hand holds the other camera alone, is that hand
    # (0: never)
    one_view_label_agreement: float | None = 0.9  # a one-view hand whose MediaPipe labels agree this much counts
    # as confidently of that side when the persons of all hands are decided together (None: never)
    one_view_person_sizes: bool = True  # a one-view hand's person: placed with each person's hand size in turn
    one_view_person_change_evidence: float = 5.0  # a one-view hand whose size-placed anchors vote this many frames
    # for one person, then as many for the other, is cut there (0: never)
    one_view_sides_together: bool = True  # two one-view hands of one person seen together in most of the shorter's
    # frames, without a stereo hand of that person, get opposite sides, the one with the weaker labels turned (false:
    # each hand's side alone); only with trusted persons (trusted_persons_min_separation_mm)
    trusted_persons_min_separation_mm: float = 600.0  # the persons' stereo hands are trusted (for the one-view sides
    # together and the pointing pins) when each person has some and their median forearm anchors lie at least this
    # far apart (nearer, they were one true person's on every development session: 144-591 mm apart, against
    # 666-1072 mm where they were right)
    one_view_pointing_keep: float | None = 0.5  # a one-view hand whose forearm points in its image towards its
    # own person's stereo hands by this much (pointing vote, in [-2, 2]) keeps that person when all hands' persons
    # are decided together (None: never); only with trusted persons
    one_view_pointing_pin: float | None = 1.0  # ... by this much towards either person: it is that person's (None:
    # never)
    # person and side
    forearm_mm: float = 250.0  # wrist-to-anchor distance for the person of a hand
    side_evidence_scale: float = 0.15  # chirality giving a full vote for one frame
    side_label_weight: float = 0.5  # MediaPipe label weight, in frames of evidence (a tie-breaker)
    mixed_label_side_weight: float = 0.5  # weight of the side vote of a pair whose views' MediaPipe labels differ
    # (its chirality was right in 88 % of such true pairs on development seeds, 98 % with agreeing labels)
    agreeing_labels_side_weight: float = 0.5  # added to the side vote of a pair whose two views' MediaPipe labels
    # agree, towards their side (the sum clipped to [-1, 1]); 0: the labels only break ties. Of the true pairs of
    # seeds 4000-6029, agreeing labels were right in 98.4 %, chirality in 95.3 % (68 % where |chirality| < 0.15)
    side_min_evidence: float = 3.0  # |side score| above which two tracklets are confidently of one side
    side_mismatch_mm: float = 40.0  # added to a hand-to-track distance whose side contradicts the track's
    persons_together: bool = True  # persons of all hands at once, one-view ones too, two hands per person at a time
    crowd_mm: float = 1000.0  # a frame where a person would hold three hands costs like an anchor this far off
    # (and no hand costs more for being far from its person: one misplaced hand does not decide)
    max_person_span_mm: float | None = 600.0  # two stereo hands whose forearm anchors are further apart are two
    # persons' (one person's: at most 565 mm on development seeds); None: no such limit
    pointing_alike_agreement: float | None = 0.5  # two stereo hands whose median wrist -> middle-MCP directions
    # agree by this much (cosine), each with pointing_alike_min_frames triangulated frames and their forearm anchors
    # within max_person_span_mm, are one person's when all hands' persons are decided together (None: no such rule)
    pointing_alike_min_frames: int = 20
    one_view_pointing_alone: float | None = 0.3  # when the stereo hands are all one person's (one hand, or all
    # pointing alike), a one-view hand whose forearm points back towards them by this much (mean cosine) is theirs,
    # one pointing at them by as much the partner's (None: neither)
    one_detection_per_view: bool = True  # a hand holds at most one detection of a camera in a frame: of two, the one
    # nearer its own detections of the neighbouring frames (false: both)
    release_unpaired_views: bool = True  # a hand-frame holding two stereo views that do not pair (landmarks not
    # reprojecting consistently) leaves free the view farther from the hand's 3D, known within
    # one_view_release_frames (false: keeps both; true needs one_detection_per_view)
    side_change_evidence: float = 5.0  # votes each side a track needs to be cut where it changes side (0: off)

    def __post_init__(self) -> None:
        bad = [f.name for f in fields(self)
               if not isinstance(getattr(self, f.name), (bool, type(None))) and getattr(self, f.name) < 0
               and not f.name.endswith("world_agreement")]  # a dot product: -1..1
        if bad:
            raise ValueError(f"association: settings must not be negative: {bad}")
        if not 1 <= self.min_landmarks <= N_LANDMARKS:
            raise ValueError(f"association: min_landmarks must be in 1..{N_LANDMARKS}, got {self.min_landmarks}")
        if self.release_unpaired_views and not self.one_detection_per_view:
            raise ValueError("association: release_unpaired_views needs one_detection_per_view (a hand holding one "
                             "detection of a camera in a frame)")
        if self.pointing_alike_min_frames < 1:
            raise ValueError(f"association: pointing_alike_min_frames must be >= 1, "
                             f"got {self.pointing_alike_min_frames}")
        if self.pointing_alike_agreement is not None and not 0.0 <= self.pointing_alike_agreement <= 1.0:
            raise ValueError(f"association: pointing_alike_agreement must be in [0, 1] or None, "
                             f"got {self.pointing_alike_agreement}")
        if self.one_view_pointing_alone is not None and not 0.0 < self.one_view_pointing_alone <= 1.0:
            raise ValueError(f"association: one_view_pointing_alone must be in (0, 1] or None, "
                             f"got {self.one_view_pointing_alone}")
        for name in ("one_view_pointing_keep", "one_view_pointing_pin"):
            if getattr(self, name) is not None and not 0.0 < getattr(self, name) <= 2.0:
                raise ValueError(f"association: {name} must be in (0, 2] or None, got {getattr(self, name)}")
        for name in ("position_smoothing", "velocity_smoothing", "velocity_decay", "merge_min_agreement",
                     "label_release_share"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"association: {name} must be in [0, 1], got {getattr(self, name)}")
        if self.cross_view_gate_px <= 0 or self.min_palm_mm >= self.max_palm_mm or self.side_evidence_scale <= 0:
            raise ValueError("association: cross_view_gate_px and side_evidence_scale must be > 0 and "
                             "min_palm_mm < max_palm_mm")
