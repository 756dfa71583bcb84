# hands3d configuration. Every tunable of every stage is here; the schema
# (workflow/schemas/config.schema.yaml) checks types and ranges and fills defaults.
# Run on your own data: snakemake --cores 2 --config sessions=/path/to/sheet.tsv

# Sessions sheet (TSV): session, camera, video, calibration[, ground_truth];
# paths relative to the sheet's folder or absolute. The default is the embedded demo.
sessions: config/demo_sessions.tsv

# The embedded synthetic demo: rendered into resources/demo/{session}/ by the
# first rule when the sheet above points there.
demo:
  cameras: [FC1, FC2]
  fps: 25.0
  sessions:
    demo01: {seed: 11, n_frames: 150}
    demo02: {seed: 22, n_frames: 150}

# Checks of each session's videos and calibrations before MediaPipe runs.
inputs:
  on_mismatch: warn      # cameras with different frame counts/rates: warn and use the
                         # common frames, or "fail" the session
  fps_tolerance: 0.01    # relative

# World unit and image size of the calibrations (README, "Calibration files"); every output is in mm.
calibration:
  units: auto            # unit of calibrations that state none (file key `units`, sheet column `units`):
                         # auto (metres or mm from the rig's median baseline), mm, cm or m
  max_padding_px: 16     # a video at most this much smaller per dimension than its calibration's image
                         # is the same image cut by codec padding (1088 -> 1080): intrinsics kept
  refine: none           # none, extrinsics or extrinsics+focal: the cameras refined from the hands by bundle
                         # adjustment before triangulation (README, "Calibration refinement"; settings below)

# Calibration refinement (calibration.refine not none): results/{session}/calibration_refined.yaml, used by
# triangulation, and calibration_refinement.json, the report. Camera 1 stays, the baseline to camera 2 is kept.
refinement:
  max_points: 3000       # confident stereo landmarks drawn into the bundle adjustment
  min_points: 200        # fewer: the cameras are kept as given
  min_confidence: 0.5    # a view whose detection score is lower is not used
  max_reprojection_error_px: 30.0   # a landmark reprojecting worse with the given cameras is not used
  loss: soft_l1          # soft_l1, huber, cauchy or linear, on each view's reprojection error
  loss_scale_px: 2.0
  max_iterations: 50
  max_condition: 1.0e+10 # the camera parameters less well constrained than this (scaled Hessian): kept
  min_improvement: 0.0   # the robust cost must fall by more than this fraction, or the cameras are kept
  max_disagreement_deg: 0.1   # the first and second half of the points, refined alone, must give every
  max_disagreement_mm: 2.0    # camera within these of each other, or the cameras are kept
  seed: 0                # of the draw of the points
  # Drift detection (README, "Calibration refinement"): each camera's rotation relative to camera 1, per window
  # of frames, from the epipolar geometry of the same landmarks; a step or a trend in it is reported in
  # calibration_refinement.json ("drift") and the report figure.
  drift: true
  drift_window_frames: 25      # frames per window
  drift_stride_frames: null    # a window every this many frames; null: half a window
  drift_min_points: 100        # fewer landmarks seen by camera 1 and the camera in a window: no estimate
  drift_min_deg: 0.3           # a smaller step (or trend over the session) of a camera's rotation is not reported
  drift_threshold: 30.0        # of the step's and the trend's likelihood-ratio statistic (chi-square, 3 dof)
  drift_floor_deg: 0.01        # added to every window's rotation sigma
  segments: false              # a bump found: the cameras also adjusted on each side of it alone (reported
                               # only; triangulation reads the one refined calibration)

# Persons first (results/{session}/bodies/{camera}.parquet): up to max_persons bodies per camera, each
# followed by its own MediaPipe Holistic on its own region of the frame; each body's hands come from crops
# around its wrists, and its identity (person, side, hand_id) from the body. The palm detector (landmarks:
# below) runs only on frames with fewer than fallback_below_persons bodies (1: frames without any body, e.g.
# the rendered demo, which has no bodies). README, "Real footage".
bodies:
  enabled: true          # false: no body stage, every hand from the palm detector
  max_persons: 2         # bodies followed per camera
  min_detection_confidence: 0.5   # MediaPipe's pose detector
  min_tracking_confidence: 0.5    # MediaPipe's pose landmarks; below it the person is lost
  search_every: 5        # frames between searches for a new person while a slot is free
  search_grid: 2         # searches alternate between the whole frame and grid x grid tiles (small persons)
  mask_margin: 0.15      # followed persons are masked out of a search (head and torso, then their box)
  region_margin: 0.3     # a followed person's region: their landmark box grown by this fraction per side
  region_follow: 0.3     # fraction of the way the region moves towards the person each frame
  duplicate_fraction: 0.1   # two slots on bodies closer than this fraction of their size: one person
  head_and_shoulders: true  # a body counts only with its nose and shoulders inside the frame
  fallback_below_persons: 1 # palm detector on frames with fewer bodies (0: never)
  anchor_fraction: 0.5   # a detection within this fraction of the forearm of a body's wrist hangs on it
  wrist_crops: true      # MediaPipe Hands on a crop around each visible wrist where Holistic found no hand
  wrist_min_visibility: 0.5
  wrist_min_detection_confidence: 0.5
  wrist_retry_every: 3   # frames before a wrist whose crop found nothing is tried again
  progress_every: 50

# Identity from the bodies (results/{session}/tracks.parquet): persons matched across cameras by their
# shoulders and hips, their views made to agree on left and right; a hand's person and side are its body's.
body_identity:
  min_visibility: 0.5    # body landmarks MediaPipe sees less are not used
  match_gate_px: 40.0    # two cameras' body tracklets are one person when their torsos reproject within this
  min_common_frames: 3
  max_view_error_px: 40.0   # a view whose body reprojects worse is left out of that body-frame
  hand_gate_px: 25.0     # with 3+ views, a hand's view reprojecting worse is left out
  unanchored: drop       # detections no body leads to, where bodies are found: drop, or strict (kept only
                         # on overwhelming evidence, below; README "Real footage" measures both)
  strict_min_frames: 10  # triangulated frames a strict track needs ...
  strict_min_views: 3    # ... half of them from this many views ...
  strict_clearance_mm: 200.0  # ... and never this close to a body joint other than its arms'
  # a person: a body of human size seen by two or more cameras (the pose detector also finds "bodies" in
  # clusters of hands, e.g. on the rendered demo; those count as no body)
  min_person_frames: 5
  min_shoulder_width_mm: 200.0
  max_shoulder_width_mm: 650.0
  min_torso_length_mm: 300.0
  max_torso_length_mm: 900.0

# MediaPipe Hands, video mode, on every frame.
# The confidences are below MediaPipe's 0.5 on purpose: a detection only reaches hands3d.parquet if
# the other view confirms it (or, in one view, its track's stereo frames do), so the association,
# not the detector, rejects false hands. On 8 rendered sessions 0.2 instead of 0.5 raised the recall
# of stereo hands by 0-20 points (median 8) with no more ghosts (README, "Measured").
landmarks:
  max_num_hands: 4
  model_complexity: 1
  min_detection_confidence: 0.2
  min_tracking_confidence: 0.2
  mirrored: false        # true only for selfie-mirrored footage
  progress_every: 50     # frames between progress lines in the log
  tiles: 2               # overlapping columns each frame is cut into, each run by its own MediaPipe (hands
                         # look larger to the palm detector): recall -2 to +16 points (median +3) on the ten
                         # sessions of README "Measured", MediaPipe time x2.3; 1: the whole frame at once
  tile_overlap: 0.25     # overlap of neighbouring tiles, fraction of the frame width (wider than a hand)
  duplicate_max_palms: 0.75    # two fits of one frame within this many palm lengths (median landmark distance)
  duplicate_min_world_agreement: 0.5    # whose MediaPipe world landmarks agree this much (median bone-direction
                                        # dot product) are one hand fitted twice: the higher handedness score is
                                        # kept (within half a palm: always); null: only within half a palm

# Cross-view and over-time hand association (results/{session}/tracks.parquet).
# Pixels of the raw images, mm. Tuned on rendered 1280x720 dyadic sessions.
association:
  # cross-view pairing
  cross_view_gate_px: 12.0    # max pair cost: median landmark reprojection error + priors
  landmark_gate_px: 25.0    # a landmark reprojecting further is inconsistent
  min_landmarks: 12    # consistent landmarks a pair needs
  min_palm_mm: 40.0    # triangulated wrist-to-MCP median length, plausible range
  max_palm_mm: 160.0
  handedness_prior_weight_px: 1.0    # cost added when the two views' MediaPipe labels disagree
  two_hands_world_agreement: 0.2    # a pair whose views' labels differ and whose MediaPipe world landmarks agree
                                    # less than this (median bone-direction dot product) looks like two hands ...
  two_hands_penalty_px: 5.0    # ... and costs this much more (development seeds 1-24: hand-frames matching no
                               # true hand 86 -> 57, matching one 6331 -> 6357; fresh seeds 4000-4029: no fewer
                               # ghosts, +22 matched, README "Scenario benchmark"); such a pair never fills a
                               # missing view either (fill_gate_px); null above: no such test
  conflict_weight: 0.5    # weight of the 2D track-conflict term (px per px)
  min_detection_score: 0.0    # detections with a lower handedness_score are ignored
  # tracks in 3D
  track_gate_mm: 100.0    # median joint distance to a track's prediction, one frame later
  track_gate_growth_mm: 5.0    # per missed frame
  track_gate_max_mm: 150.0
  gap_penalty_mm: 5.0    # per missed frame: a hand prefers the track that saw it last
  slide_penalty: 0.5    # cost (mm, or px in 2D) per mm a one-view track slides along its ray
  mono_gate_px: 80.0    # median 2D distance to the predicted projection, one frame later
  mono_gate_growth_px: 8.0    # per missed frame
  mono_gate_max_px: 150.0
  mono_depth_growth_mm: 20.0    # unobserved motion along the viewing ray allowed per one-view frame
  mono_depth_max_mm: 400.0
  max_gap_frames: 15    # frames a track survives without any detection
  min_track_frames: 5    # triangulated frames needed to keep a track
  position_smoothing: 0.8    # alpha of the alpha-beta filter (1 = trust the measurement)
  velocity_smoothing: 0.4    # beta of the alpha-beta filter
  velocity_decay: 0.85    # velocity persistence per frame without a detection
  # offline passes
  stitch_max_gap_frames: 100    # longest gap bridged between two tracklets of one hand
  stitch_gate_mm: 150.0    # centroid distance allowed across a gap ...
  stitch_speed_mm: 10.0    # ... plus this per gap frame
  stitch_stereo_gaps: true    # the gap counted between the tracklets' triangulated frames: a one-view tail of one
                              # may reach into the next one's first frames (the overlapping detections go to the
                              # tracklet with the nearer triangulated frame); false: between all their detections
  stitch_person_margin_mm: 100.0    # two tracklets whose forearm anchors lie at least this far on the two persons'
                                    # opposite sides (along the axis that splits them) are not stitched (null: off)
  merge_overlapping: true    # merge tracks that overlap in time but agree in 2D (one hand, two tracks)
  merge_min_agreement: 0.6    # fraction of each one's detections that must lie on the other's hand
  extend_backward: true    # attach one-view detections before a track's first triangulated frame
  repair_splits: true    # cross-view repair: a clear stereo pair whose views sit on two tracks is given one
  repair_gate_px: 8.0    # a clear pair's median reprojection error at most this ...
  repair_margin_px: 3.0    # ... and lower by this than any other pair of either detection
  repair_min_frames: 3    # clear pairs of the same two tracks a run needs to be repaired
  ghost_cost_ratio: 0.0    # > 0: a hand whose pairs' median reprojection error is this many times the session's
                           # is taken for two one-view hands paired by accident and dropped; 0 (default): never
                           # (at 2.0 it removes ghosts but also true hands: README, "Scenario benchmark")
  ghost_min_world_agreement: 0.4    # a hand whose two views' MediaPipe world landmarks agree less (median over its
                                    # pairs of the bones' direction dot product; one hand's views: 0.8, two
                                    # hands': 0) ...
  ghost_min_mixed_labels: 0.55    # ... and more than this fraction of whose pairs have views with differing
                                  # MediaPipe labels is a ghost of two one-view hands and dropped (null: the world
                                  # check alone, which also drops true hands; ghost_min_world_agreement null: never)
  ghost_opposed_world_agreement: -0.25    # a hand whose pairs' world landmarks agree less than this (their bones
                                          # point apart) ...
  ghost_opposed_cost_ratio: 1.8    # ... and whose median pair error is at least this many times the session's is
                                   # a ghost whatever its labels: two hands whose labels agree by chance (development
                                   # seeds 9000-12029, association alone: 4 sessions changed, all better; null above:
                                   # never)
  fill_gate_px: 25.0    # a hand-frame held by one view gets the other view's free detection when their pair costs
                        # at most this (px) and triangulates near the hand's 3D track (0: never), unless the
                        # two views look like two hands (two_hands_world_agreement; development seeds: hand-frames
                        # matching no true hand +26 without that test, +3 with it; matching one +101, +91)
  fill_after_one_view: true    # the same once more when the one-view hands are linked and joined to the stereo
                               # hands, whose detections may hold a frame whose other view lies free
  fill_checks_palm: false    # true: a filled pair's triangulated palm must also lie within min_palm_mm..max_palm_mm;
                             # false: the hand's 3D track gate alone says whether the pair is the hand (a hand with
                             # one view's detection 12-40 px off can triangulate a palm of 23-39 mm, README
                             # "Scenario benchmark")
  fill_two_hands_max_mm: 20.0    # a pair whose two views look like two hands (above) still fills when it triangulates
                                 # within this (median joint distance) of the hand's 3D interpolated between its
                                 # triangulated frames: one view is then a mirror-image fit of the hand (seeds
                                 # 9000-9029, association alone: frames_to_recover <= 5 in 14 -> 16 sessions); null:
                                 # never
  same_hand_max_overlap: 0.1    # two stereo hands of one person and side sharing at most this share of their
                                # triangulated frames (of the shorter's) are one hand cut in two (a person has one
                                # left and one right hand); null: never joined
  one_view_tracks: true    # detections no stereo track took, linked per camera: hands seen by one camera only,
                           # with a person and a side (their 3D needs mono.from_size)
  one_view_release_frames: 15    # a stereo hand's one-view detections further than this from all its triangulated
                                 # frames are taken off it and go to the one-view hands (a track followed by one
                                 # camera alone may pass onto another hand); same_hands joins them back when their
                                 # person and side are the hand's; 0: never
  label_release_min_frames: 3    # a run of at least this many consecutive one-view frames of one camera on a
                                 # stereo hand with a confident side is taken off it (to the one-view hands) when
  label_release_share: 0.7       # this share of its score-weighted MediaPipe labels say the other side and
  label_release_min_palms: 1.0   # its detections lie this many projected palm lengths (median) from the hand's
                                 # interpolated 3D: the track went on in one camera onto another hand (tuned on
                                 # 264 sessions of seeds 1-24, 1000-8029; README "Scenario benchmark"); 0 frames:
                                 # never, 0 palms: wherever they lie
  one_view_min_frames: 25    # detections such a hand needs
  one_view_pair_min_frames: 5    # a one-view hand not joined to a stereo hand whose detections pair consistently
                                 # (pair cost without the palm's range within cross_view_gate_px, views not looking
                                 # like two hands) with a stereo hand's lone other view in at least this many frames,
                                 # and in most frames where that hand holds the other camera alone, is that hand
                                 # (0: never)
  one_view_label_agreement: 0.9    # a one-view hand whose MediaPipe labels agree this much (score-weighted) counts
                                   # as confidently of that side when all hands' persons are decided together
                                   # (a person never holds two such hands of one side at once); null: never
  one_view_person_sizes: true    # a one-view hand's person: placed with each person's hand size (from their stereo
                                 # hands) in turn, the nearer person wins; false: one size for everyone
  one_view_person_change_evidence: 5.0    # a one-view hand whose size-placed forearm anchors vote this many frames
                                          # for one person, then as many for the other, is cut there (0: never)
  one_view_sides_together: true    # two one-view hands of one person seen together in most of the shorter's
                                   # frames, without a stereo hand of that person, get opposite sides, the
                                   # weaker labels turned (false: each alone); only with trusted persons (below)
  trusted_persons_min_separation_mm: 600.0    # the persons' stereo hands are trusted (for the sides together and
                                              # the pointing pins) when each person has some and their median
                                              # forearm anchors lie at least this far apart (nearer, they were one
                                              # true person's on every development session: 144-591 mm apart,
                                              # against 666-1072 mm where they were right)
  one_view_pointing_keep: 0.5    # a one-view hand whose forearm points, in its image, towards its own person's
                                 # stereo hands by this much (cos to them minus cos to the partner's, in [-2, 2])
                                 # keeps that person when all hands' persons are decided together (null: never);
                                 # only with trusted persons (above)
  one_view_pointing_pin: 1.0    # ... by this much towards either person: it is that person's (null: never)
  # person and side
  forearm_mm: 250.0    # wrist-to-anchor distance for the person of a hand
  side_evidence_scale: 0.15    # chirality giving a full vote for one frame
  side_label_weight: 0.5    # MediaPipe label weight, in frames of evidence (a tie-breaker)
  mixed_label_side_weight: 0.5    # weight of the 3D side vote of a pair whose two views' MediaPipe labels differ
  agreeing_labels_side_weight: 0.5    # added to the 3D side vote (in [-1, 1]) of a pair whose two views' MediaPipe
                                      # labels agree, towards their side, the sum clipped to [-1, 1]: a flat or
                                      # stretched hand's chirality misleads, two agreeing labels rarely do (0: the
                                      # labels only break ties; 1 cancels a full geometric vote)
  side_min_evidence: 3.0    # |side score| above which two tracklets are confidently of one side
  side_mismatch_mm: 40.0    # added to a hand-to-track distance whose side contradicts the track's
  one_detection_per_view: true    # a hand holds at most one detection of a camera in a frame: where joined parts
                                  # overlap, the one nearer its own detections of the neighbouring frames stays, the
                                  # other is left free (false: the hand keeps both and the reconstruction takes one)
  release_unpaired_views: true    # a hand-frame holding a detection of each stereo camera that do not pair (their
                                  # landmarks do not reproject consistently) holds two hands: the view farther
                                  # from the hand's 3D (interpolated between its consistent stereo frames) is left
                                  # free, if a consistent stereo frame of the hand lies within
                                  # one_view_release_frames (false: the hand keeps both; true needs
                                  # one_detection_per_view)
  side_change_evidence: 5.0    # a track whose 3D hands vote this many frames for one side, then as many for the
                               # other, has passed to another hand: it is cut there (0: never); twice as many for
                               # a part between two changes
  persons_together: true    # the persons of all hands at once, the one-view hands too: two persons, each with
                            # at most two hands at a time (false: the stereo hands alone, then the one-view ones)
  crowd_mm: 1000.0    # a frame where a person would hold three hands (or two of one side) costs like a hand-frame
                      # this far from its person's centre, which is also the most a hand-frame costs for that
  max_person_span_mm: 600.0    # two stereo hands whose forearm anchors are further apart are two persons' (one
                               # person's were at most 565 mm apart on 24 development sessions); null: no limit
  pointing_alike_agreement: 0.5    # two stereo hands whose median wrist -> middle-MCP directions agree by this
                                   # much (cosine), each with pointing_alike_min_frames triangulated frames and
                                   # their forearm anchors within max_person_span_mm, are one person's when all
                                   # hands' persons are decided together: two persons across a table point their
                                   # hands towards each other (null: no such rule)
  pointing_alike_min_frames: 20
  one_view_pointing_alone: 0.3    # when the stereo hands are all one person's (one hand, or all pointing alike),
                                  # a one-view hand whose forearm points back towards them by this much (mean
                                  # cosine in its image) is theirs, one pointing at them by as much the partner's
                                  # (null: neither)

# Undistortion, confidence-weighted DLT, refinement through the full lens model.
triangulation:
  refine: true
  loss: soft_l1          # soft_l1, huber or linear
  loss_scale_px: 4.0
  max_iterations: 15
  exclude_worst_view_px: null   # with 3+ views, drop the worst view of a point above this error

# What reaches hands3d.parquet. Lengths in the calibration's world units (mm).
filtering:
  min_confidence: 0.5            # a view whose detection score is lower is not used
  max_reprojection_error_px: 30.0
  require_complete: true         # keep a hand-frame only with all 21 landmarks
  max_bone_length: 120.0
  max_hand_span: 280.0
  landmark_sigma_px: 9.0         # 2D landmark noise (px), propagated through the triangulation to depth_sigma_mm
  max_depth_sigma_mm: null       # drop landmarks stated less certain than this along their ray (mm); null: off

# Constant bone lengths: per track, the 20 bone lengths (and 8 distances across the palm) are the
# medians over its best stereo frames; the stereo hands are refined as whole hands with them as soft
# constraints, one-view hands use them as the hand's known shape.
bones:
  enabled: true
  sigma_mm: 1.5                  # residual scale of a bone-length term; smaller holds the lengths tighter
  best_fraction: 0.5             # share of a track's stereo frames used, lowest reprojection error first
  min_stereo_frames: 5           # a track with fewer stereo frames gets no lengths (and no mono rows)

# Hands seen by one camera only (method "mono", n_views 1): that view's landmarks, the track's bone
# lengths and palm, its landmarks predicted from the nearest stereo frames (the prior) and MediaPipe's
# world-landmark bone directions. Depth from one view is poorly conditioned: far from a stereo frame
# the prediction is poor too: such hand-frames are dropped, or, with from_size, solved from the hand's size.
mono:
  enabled: true
  max_frames_from_stereo: 5      # frames from the track's nearest stereo frame (on the scenario benchmark, 8-12 %
                                 # of the one-view hand-frames 6-8 frames away were over 100 mm off: ghosts)
  prior_sigma_mm: 3.0            # uncertainty of the predicted hand position next to a stereo frame ...
  prior_sigma_growth_mm: 8.0     # ... growing by this much per frame away from it
  max_prior_sigmas: 1.5          # drop a fit whose hand ends this many prior sigmas from its prediction
                                 # (a detection of another hand, an unpredictable motion); null: keep all
  shape_sigma_mm: 25.0           # MediaPipe world-landmark bone directions; null: not used
  from_failed_stereo: true       # also hand-frames seen by two views whose stereo result failed the filters
                                 # (from the view that fits the track best): +0-3 % recall, no more ghosts
  depth_sigma_mm: 8.0            # measured error of a one-view landmark along its ray next to a stereo frame ...
  depth_sigma_growth_mm: 5.0     # ... growing by this much per frame from the track's nearest stereo frame
  from_size: false               # true: further from stereo, or in a track never seen in stereo, depth from
                                 # the hand's size in the image (its link lengths); off by default: its errors
                                 # (a hand never seen in stereo: median 160-190 mm on the scenario benchmark,
                                 # 8-9 % of the distance with the person's other hand's size) make ghosts
                                 # (README "One-view hands", "What limits depth from size")
  size_sigma_track: 0.07         # relative uncertainty of that size (its depth_sigma_mm) by where the lengths
  size_sigma_person: 0.13        # come from: the track's stereo frames, the person's other hand, the
  size_sigma_session: 0.3        # session's other hands, MediaPipe's world landmarks (README "One-view hands")
  size_sigma_mediapipe: 0.4
  from_body: true                # one-view hand-frames the stereo prediction did not place (however far from
                                 # stereo) whose person's body another camera sees (persons first): depth from
                                 # the body's wrist there, triangulated with the hand's wrist, combined with the
                                 # size's (README "One-view hands at a body's wrist"); no bodies: no effect
  body_wrist_sigma_px: 15.0      # noise of a body's wrist as the hand's wrist (its depth_sigma_mm; measured on
                                 # Demo_SinglePerson, reported on Demo_MultiPerson)
  body_wrist_gate_px: 20.0       # a wrist triangulation reprojecting worse is not used; null: every one

# Short gaps of a track between two reconstructed frames are filled by linear interpolation
# (method "interpolated", n_views 0, no reprojection error). No other hand-frame is made up.
interpolation:
  enabled: true
  max_gap_frames: 5              # longest gap filled, frames
  max_speed_change_mm: 15.0      # the hand's velocity into and out of the gap (mm/frame) must match the
                                 # straight line through it this closely (a hand lost while speeding away
                                 # is not filled in); null: no check
  max_detection_distance_px: 40.0  # a gap whose filled hand lands further (median px) from the track's own
                                 # detections in it (seen, not reconstructed) is not filled; null: no check
  mono_endpoints: false          # true: also fill next to a one-view hand-frame (its depth error, tens of
                                 # mm, runs through the gap); false: only between two stereo hand-frames
  depth_sigma_growth_mm: 5.0     # depth_sigma_mm of a filled landmark: its endpoints', combined with this
                                 # much per frame from the nearer endpoint

# Zero-lag smoothing of each track's landmarks over its runs of consecutive frames (never across a
# longer gap); results/{session}/hands3d_raw.parquet keeps the values before smoothing.
smoothing:
  enabled: true
  acceleration_sigma_mm: 3.0     # expected landmark acceleration, mm/frame^2; smaller smooths more
  stereo_sigma_mm: 5.0           # noise of a stereo landmark
  mono_lateral_sigma_mm: 5.0     # noise of a mono landmark across its camera ray ...
  mono_depth_sigma_mm: 50.0      # ... and along it (the neighbours' stereo frames then fix its depth)

# Each track's side decided again from its final 3D hands (hands3d.parquet; tracks.parquet keeps the association's):
# its complete stereo hand-frames vote with their chirality; one person, one left and one right hand.
sides:
  enabled: true
  evidence_scale: 0.15           # chirality giving one full vote for one hand-frame
  min_evidence: 3.0              # votes for the other side a track needs to be relabelled
  max_overlap: 0.1               # share of frames two tracks of one person may share on one side

# Ground-truth evaluation, where the sheet names a ground_truth file.
evaluation:
  match_threshold: 100.0         # mm; a reconstructed and a true hand further apart are not a match

# Overlay videos results/{session}/overlay/{camera}.mp4: MediaPipe's 2D detections in green, the
# reprojected 3D landmarks in red, labels (hand_id, person, side, method) and the frame number.
overlays:
  enabled: true          # false: `snakemake` skips them; `snakemake overlays` or one file still makes them
  blur_faces: true       # MediaPipe face detector; faces it misses stay visible (README, "Overlay videos")
  face_model: 1          # 0: short range (faces within ~2 m of the camera), 1: full range (~5 m)
  face_min_confidence: 0.5
  face_margin: 0.25      # each face box grows by this fraction of its size on every side
  face_hold_frames: 5    # a face stays blurred where it was for this many frames after the detector loses it
  point_radius_px: 4     # reprojected 3D landmarks; the 2D detections are drawn 2 px larger
  line_thickness_px: 2
  font_scale: 0.6
  progress_every: 50     # frames between progress lines in the log

# Exports for other tools (README, "Exports").
exports:
  csv: true              # results/{session}/exports/hands3d_wide.csv, one row per frame and hand
  trc: true              # results/{session}/exports/trc/hand_{id}_person{p}_{side}.trc (OpenSim, Pose2Sim)
  trc_units: mm          # mm or m (converted from the calibration's world units, taken to be mm)
  trc_min_frames: 1      # hand tracks reconstructed in fewer frames get no TRC file

# Memory (mem_mb) of the jobs that hold a whole session: per stage a line through measured peaks,
# peak MB = base_mb + kb_per_unit / 1000 x frames x cameras x hands (hands: landmarks.max_num_hands, or
# 2 x bodies.max_persons if more); a job asks for max(min_mb, headroom x peak) x its attempt. Measured on
# synthetic landmarks with `python -m hands3d.analysis.benchmark_memory` (README, "Memory").
memory:
  headroom: 1.3
  min_mb: 1000
  # per stage: [base_mb, kb_per_unit]
  associate_hands: [135.0, 9.58]
  triangulate_hands: [201.0, 19.28]
  evaluate_session: [258.0, 8.79]
