$schema: "https://json-schema.org/draft/2020-12/schema"
description: hands3d configuration (config/config.yaml)
type: object
properties:
  sessions:
    type: string
    description: path of the sessions sheet (TSV)
  demo:
    type: object
    default: {}
    properties:
      cameras:
        type: array
        items: {type: string, pattern: "^[A-Za-z0-9_-]+$"}
        minItems: 2
        default: [FC1, FC2]
      fps: {type: number, exclusiveMinimum: 0, default: 25.0}
      sessions:
        type: object
        default: {demo01: {seed: 11, n_frames: 150}, demo02: {seed: 22, n_frames: 150}}
        propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
        additionalProperties:
          type: object
          properties:
            seed: {type: integer, minimum: 0}
            n_frames: {type: integer, minimum: 1}
          required: [seed, n_frames]
          additionalProperties: false
    additionalProperties: false
  inputs:
    type: object
    default: {}
    properties:
      on_mismatch: {type: string, enum: [warn, fail], default: warn}
      fps_tolerance: {type: number, minimum: 0, maximum: 1, default: 0.01}
    additionalProperties: false
  calibration:
    type: object
    default: {}
    properties:
      units: {type: string, enum: [auto, mm, cm, m], default: auto}
      max_padding_px: {type: integer, minimum: 0, default: 16}
      refine: {type: string, enum: [none, extrinsics, extrinsics+focal], default: none}
    additionalProperties: false
  refinement:
    type: object
    default: {}
    properties:
      max_points: {type: integer, minimum: 1, default: 3000}
      min_points: {type: integer, minimum: 1, default: 200}
      min_confidence: {type: number, minimum: 0, maximum: 1, default: 0.5}
      max_reprojection_error_px: {type: number, exclusiveMinimum: 0, default: 30.0}
      loss: {type: string, enum: [linear, soft_l1, huber, cauchy], default: soft_l1}
      loss_scale_px: {type: number, exclusiveMinimum: 0, default: 2.0}
      max_iterations: {type: integer, minimum: 1, default: 50}
      max_condition: {type: number, exclusiveMinimum: 1, default: 1.0e+10}
      min_improvement: {type: number, minimum: 0, maximum: 1, default: 0.0}
      max_disagreement_deg: {type: number, exclusiveMinimum: 0, default: 0.1}
      max_disagreement_mm: {type: number, exclusiveMinimum: 0, default: 2.0}
      seed: {type: integer, minimum: 0, default: 0}
      drift: {type: boolean, default: true}
      drift_window_frames: {type: integer, minimum: 2, default: 25}
      drift_stride_frames: {type: [integer, "null"], minimum: 1, default: null}
      drift_min_points: {type: integer, minimum: 3, default: 100}
      drift_min_deg: {type: number, minimum: 0, default: 0.3}
      drift_threshold: {type: number, exclusiveMinimum: 0, default: 30.0}
      drift_floor_deg: {type: number, exclusiveMinimum: 0, default: 0.01}
      segments: {type: boolean, default: false}
    additionalProperties: false
  bodies:
    type: object
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      max_persons: {type: integer, minimum: 1, maximum: 8, default: 2}
      min_detection_confidence: {type: number, minimum: 0, maximum: 1, default: 0.5}
      min_tracking_confidence: {type: number, minimum: 0, maximum: 1, default: 0.5}
      search_every: {type: integer, minimum: 1, default: 5}
      search_grid: {type: integer, minimum: 1, maximum: 4, default: 2}
      mask_margin: {type: number, minimum: 0, default: 0.15}
      region_margin: {type: number, minimum: 0, default: 0.3}
      region_follow: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.3}
      duplicate_fraction: {type: number, minimum: 0, maximum: 1, default: 0.1}
      head_and_shoulders: {type: boolean, default: true}
      fallback_below_persons: {type: integer, minimum: 0, maximum: 8, default: 1}
      anchor_fraction: {type: number, minimum: 0, default: 0.5}
      wrist_crops: {type: boolean, default: true}
      wrist_min_visibility: {type: number, minimum: 0, maximum: 1, default: 0.5}
      wrist_min_detection_confidence: {type: number, minimum: 0, maximum: 1, default: 0.5}
      wrist_retry_every: {type: integer, minimum: 1, default: 3}
      progress_every: {type: integer, minimum: 1, default: 50}
    additionalProperties: false
  body_identity:
    type: object
    default: {}
    properties:
      min_visibility: {type: number, minimum: 0, maximum: 1, default: 0.5}
      match_gate_px: {type: number, exclusiveMinimum: 0, default: 40.0}
      min_common_frames: {type: integer, minimum: 1, default: 3}
      max_view_error_px: {type: number, exclusiveMinimum: 0, default: 40.0}
      hand_gate_px: {type: number, exclusiveMinimum: 0, default: 25.0}
      unanchored: {type: string, enum: [drop, strict], default: drop}
      strict_min_frames: {type: integer, minimum: 1, default: 10}
      strict_min_views: {type: integer, minimum: 2, default: 3}
      strict_clearance_mm: {type: number, minimum: 0, default: 200.0}
      min_person_frames: {type: integer, minimum: 1, default: 5}
      min_shoulder_width_mm: {type: number, minimum: 0, default: 200.0}
      max_shoulder_width_mm: {type: number, minimum: 0, default: 650.0}
      min_torso_length_mm: {type: number, minimum: 0, default: 300.0}
      max_torso_length_mm: {type: number, minimum: 0, default: 900.0}
    additionalProperties: false
  landmarks:
    type: object
    default: {}
    properties:
      max_num_hands: {type: integer, minimum: 1, maximum: 16, default: 4}
      model_complexity: {type: integer, enum: [0, 1], default: 1}
      min_detection_confidence: {type: number, minimum: 0, maximum: 1, default: 0.2}
      min_tracking_confidence: {type: number, minimum: 0, maximum: 1, default: 0.2}
      mirrored: {type: boolean, default: false}
      progress_every: {type: integer, minimum: 1, default: 50}
      tiles: {type: integer, minimum: 1, maximum: 8, default: 2}
      tile_overlap: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.25}
      duplicate_max_palms: {type: number, minimum: 0.5, default: 0.75}
      duplicate_min_world_agreement: {type: [number, "null"], minimum: -1, maximum: 1, default: 0.5}
    additionalProperties: false
  association:
    type: object
    default: {}
    properties:
      cross_view_gate_px: {type: number, exclusiveMinimum: 0, default: 12.0}
      landmark_gate_px: {type: number, minimum: 0, default: 25.0}
      min_landmarks: {type: integer, minimum: 1, maximum: 21, default: 12}
      min_palm_mm: {type: number, minimum: 0, default: 40.0}
      max_palm_mm: {type: number, minimum: 0, default: 160.0}
      handedness_prior_weight_px: {type: number, minimum: 0, default: 1.0}
      two_hands_world_agreement: {type: [number, "null"], minimum: -1, maximum: 1, default: 0.2}
      two_hands_penalty_px: {type: number, minimum: 0, default: 5.0}
      conflict_weight: {type: number, minimum: 0, default: 0.5}
      min_detection_score: {type: number, minimum: 0, default: 0.0}
      track_gate_mm: {type: number, minimum: 0, default: 100.0}
      track_gate_growth_mm: {type: number, minimum: 0, default: 5.0}
      track_gate_max_mm: {type: number, minimum: 0, default: 150.0}
      gap_penalty_mm: {type: number, minimum: 0, default: 5.0}
      slide_penalty: {type: number, minimum: 0, default: 0.5}
      mono_gate_px: {type: number, minimum: 0, default: 80.0}
      mono_gate_growth_px: {type: number, minimum: 0, default: 8.0}
      mono_gate_max_px: {type: number, minimum: 0, default: 150.0}
      mono_depth_growth_mm: {type: number, minimum: 0, default: 20.0}
      mono_depth_max_mm: {type: number, minimum: 0, default: 400.0}
      max_gap_frames: {type: integer, minimum: 0, default: 15}
      min_track_frames: {type: integer, minimum: 0, default: 5}
      position_smoothing: {type: number, minimum: 0, maximum: 1, default: 0.8}
      velocity_smoothing: {type: number, minimum: 0, maximum: 1, default: 0.4}
      velocity_decay: {type: number, minimum: 0, maximum: 1, default: 0.85}
      stitch_max_gap_frames: {type: integer, minimum: 0, default: 100}
      stitch_gate_mm: {type: number, minimum: 0, default: 150.0}
      stitch_speed_mm: {type: number, minimum: 0, default: 10.0}
      stitch_stereo_gaps: {type: boolean, default: true}
      stitch_person_margin_mm: {type: [number, "null"], minimum: 0, default: 100.0}
      merge_overlapping: {type: boolean, default: true}
      merge_min_agreement: {type: number, minimum: 0, maximum: 1, default: 0.6}
      extend_backward: {type: boolean, default: true}
      repair_splits: {type: boolean, default: true}
      repair_gate_px: {type: number, exclusiveMinimum: 0, default: 8.0}
      repair_margin_px: {type: number, minimum: 0, default: 3.0}
      repair_min_frames: {type: integer, minimum: 1, default: 3}
      ghost_cost_ratio: {type: number, minimum: 0, default: 0.0}
      ghost_min_world_agreement: {type: [number, "null"], minimum: -1, maximum: 1, default: 0.4}
      ghost_min_mixed_labels: {type: [number, "null"], minimum: 0, maximum: 1, default: 0.55}
      ghost_opposed_world_agreement: {type: [number, "null"], minimum: -1, maximum: 1, default: -0.25}
      ghost_opposed_cost_ratio: {type: number, minimum: 0, default: 1.8}
      fill_gate_px: {type: number, minimum: 0, default: 25.0}
      fill_after_one_view: {type: boolean, default: true}
      fill_checks_palm: {type: boolean, default: false}
      fill_two_hands_max_mm: {type: [number, "null"], exclusiveMinimum: 0, default: 20.0}
      same_hand_max_overlap: {type: [number, "null"], minimum: 0, maximum: 1, default: 0.1}
      one_view_tracks: {type: boolean, default: true}
      one_view_release_frames: {type: integer, minimum: 0, default: 15}
      label_release_min_frames: {type: integer, minimum: 0, default: 3}
      label_release_share: {type: number, minimum: 0, maximum: 1, default: 0.7}
      label_release_min_palms: {type: number, minimum: 0, default: 1.0}
      one_view_min_frames: {type: integer, minimum: 1, default: 25}
      one_view_pair_min_frames: {type: integer, minimum: 0, default: 5}
      one_view_label_agreement: {type: [number, "null"], minimum: 0.5, maximum: 1, default: 0.9}
      one_view_person_sizes: {type: boolean, default: true}
      one_view_person_change_evidence: {type: number, minimum: 0, default: 5.0}
      one_view_sides_together: {type: boolean, default: true}
      trusted_persons_min_separation_mm: {type: number, minimum: 0, default: 600.0}
      one_view_pointing_keep: {type: [number, "null"], exclusiveMinimum: 0, maximum: 2, default: 0.5}
      one_view_pointing_pin: {type: [number, "null"], exclusiveMinimum: 0, maximum: 2, default: 1.0}
      forearm_mm: {type: number, minimum: 0, default: 250.0}
      side_evidence_scale: {type: number, exclusiveMinimum: 0, default: 0.15}
      side_label_weight: {type: number, minimum: 0, default: 0.5}
      mixed_label_side_weight: {type: number, minimum: 0, maximum: 1, default: 0.5}
      agreeing_labels_side_weight: {type: number, minimum: 0, maximum: 1, default: 0.5}
      side_min_evidence: {type: number, minimum: 0, default: 3.0}
      side_mismatch_mm: {type: number, minimum: 0, default: 40.0}
      persons_together: {type: boolean, default: true}
      crowd_mm: {type: number, minimum: 0, default: 1000.0}
      max_person_span_mm: {type: [number, "null"], exclusiveMinimum: 0, default: 600.0}
      pointing_alike_agreement: {type: [number, "null"], minimum: 0, maximum: 1, default: 0.5}
      pointing_alike_min_frames: {type: integer, minimum: 1, default: 20}
      one_view_pointing_alone: {type: [number, "null"], exclusiveMinimum: 0, maximum: 1, default: 0.3}
      one_detection_per_view: {type: boolean, default: true}
      release_unpaired_views: {type: boolean, default: true}
      side_change_evidence: {type: number, minimum: 0, default: 5.0}
    additionalProperties: false
  triangulation:
    type: object
    default: {}
    properties:
      refine: {type: boolean, default: true}
      loss: {type: string, enum: [soft_l1, huber, linear], default: soft_l1}
      loss_scale_px: {type: number, exclusiveMinimum: 0, default: 4.0}
      max_iterations: {type: integer, minimum: 0, maximum: 200, default: 15}
      exclude_worst_view_px: {type: [number, "null"], exclusiveMinimum: 0, default: null}
    additionalProperties: false
  filtering:
    type: object
    default: {}
    properties:
      min_confidence: {type: number, minimum: 0, maximum: 1, default: 0.5}
      max_reprojection_error_px: {type: [number, "null"], exclusiveMinimum: 0, default: 30.0}
      require_complete: {type: boolean, default: true}
      max_bone_length: {type: [number, "null"], exclusiveMinimum: 0, default: 120.0}
      max_hand_span: {type: [number, "null"], exclusiveMinimum: 0, default: 280.0}
      landmark_sigma_px: {type: number, exclusiveMinimum: 0, default: 9.0}
      max_depth_sigma_mm: {type: [number, "null"], exclusiveMinimum: 0, default: null}
    additionalProperties: false
  bones:
    type: object
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      sigma_mm: {type: number, exclusiveMinimum: 0, default: 1.5}
      best_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.5}
      min_stereo_frames: {type: integer, minimum: 1, default: 5}
    additionalProperties: false
  mono:
    type: object
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      max_frames_from_stereo: {type: integer, minimum: 1, default: 5}
      prior_sigma_mm: {type: number, exclusiveMinimum: 0, default: 3.0}
      prior_sigma_growth_mm: {type: number, minimum: 0, default: 8.0}
      max_prior_sigmas: {type: [number, "null"], exclusiveMinimum: 0, default: 1.5}
      shape_sigma_mm: {type: [number, "null"], exclusiveMinimum: 0, default: 25.0}
      from_failed_stereo: {type: boolean, default: true}
      depth_sigma_mm: {type: number, exclusiveMinimum: 0, default: 8.0}
      depth_sigma_growth_mm: {type: number, minimum: 0, default: 5.0}
      from_size: {type: boolean, default: false}
      size_sigma_track: {type: number, exclusiveMinimum: 0, default: 0.07}
      size_sigma_person: {type: number, exclusiveMinimum: 0, default: 0.13}
      size_sigma_session: {type: number, exclusiveMinimum: 0, default: 0.3}
      size_sigma_mediapipe: {type: number, exclusiveMinimum: 0, default: 0.4}
      from_body: {type: boolean, default: true}
      body_wrist_sigma_px: {type: number, exclusiveMinimum: 0, default: 15.0}
      body_wrist_gate_px: {type: [number, "null"], exclusiveMinimum: 0, default: 20.0}
    additionalProperties: false
  interpolation:
    type: object
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      max_gap_frames: {type: integer, minimum: 1, maximum: 1000, default: 5}
      max_speed_change_mm: {type: [number, "null"], exclusiveMinimum: 0, default: 15.0}
      max_detection_distance_px: {type: [number, "null"], exclusiveMinimum: 0, default: 40.0}
      mono_endpoints: {type: boolean, default: false}
      depth_sigma_growth_mm: {type: number, minimum: 0, default: 5.0}
    additionalProperties: false
  smoothing:
    type: object
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      acceleration_sigma_mm: {type: number, exclusiveMinimum: 0, default: 3.0}
      stereo_sigma_mm: {type: number, exclusiveMinimum: 0, default: 5.0}
      mono_lateral_sigma_mm: {type: number, exclusiveMinimum: 0, default: 5.0}
      mono_depth_sigma_mm: {type: number, exclusiveMinimum: 0, default: 50.0}
    additionalProperties: false
  sides:
    type: object
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      evidence_scale: {type: number, exclusiveMinimum: 0, default: 0.15}
      min_evidence: {type: number, minimum: 0, default: 3.0}
      max_overlap: {type: number, minimum: 0, maximum: 1, default: 0.1}
    additionalProperties: false
  evaluation:
    type: object
    default: {}
    properties:
      match_threshold: {type: number, exclusiveMinimum: 0, default: 100.0}
    additionalProperties: false
  overlays:
    type: object
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      blur_faces: {type: boolean, default: true}
      face_model: {type: integer, enum: [0, 1], default: 1}
      face_min_confidence: {type: number, minimum: 0, maximum: 1, default: 0.5}
      face_margin: {type: number, minimum: 0, maximum: 2, default: 0.25}
      face_hold_frames: {type: integer, minimum: 0, maximum: 1000, default: 5}
      point_radius_px: {type: integer, minimum: 1, maximum: 50, default: 4}
      line_thickness_px: {type: integer, minimum: 1, maximum: 50, default: 2}
      font_scale: {type: number, exclusiveMinimum: 0, maximum: 10, default: 0.6}
      progress_every: {type: integer, minimum: 1, default: 50}
    additionalProperties: false
  exports:
    type: object
    default: {}
    properties:
      csv: {type: boolean, default: true}
      trc: {type: boolean, default: true}
      trc_units: {type: string, enum: [mm, m], default: mm}
      trc_min_frames: {type: integer, minimum: 1, default: 1}
    additionalProperties: false
  memory:
    type: object
    default: {}
    properties:
      headroom: {type: number, minimum: 1, default: 1.3}
      min_mb: {type: integer, minimum: 1, default: 1000}
      associate_hands: {type: array, items: {type: number, minimum: 0}, minItems: 2, maxItems: 2, default: [135.0, 9.58]}
      triangulate_hands: {type: array, items: {type: number, minimum: 0}, minItems: 2, maxItems: 2, default: [201.0, 19.28]}
      evaluate_session: {type: array, items: {type: number, minimum: 0}, minItems: 2, maxItems: 2, default: [258.0, 8.79]}
    additionalProperties: false
required: [sessions]
additionalProperties: false
