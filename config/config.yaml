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
  max_reprojection_error_px: 15.0
  require_complete: true         # keep a hand-frame only with all 21 landmarks
  max_bone_length: 120.0
  max_hand_span: 280.0

# Ground-truth evaluation, where the sheet names a ground_truth file.
evaluation:
  match_threshold: 100.0         # mm; a reconstructed and a true hand further apart are not a match
