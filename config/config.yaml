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

# MediaPipe Hands, video mode, on every frame.
landmarks:
  max_num_hands: 4
  model_complexity: 1
  min_detection_confidence: 0.5
  min_tracking_confidence: 0.5
  mirrored: false        # true only for selfie-mirrored footage
  progress_every: 50     # frames between progress lines in the log

# Cross-view and over-time hand association (results/{session}/tracks.parquet).
# Empty means the defaults listed in README, "Configuration".
association: {}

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
