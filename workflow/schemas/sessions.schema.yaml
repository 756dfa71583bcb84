$schema: "https://json-schema.org/draft/2020-12/schema"
description: one row of the sessions sheet (one session x camera)
type: object
properties:
  session: {type: string, pattern: "^[A-Za-z0-9_-]+$", description: session name}
  camera: {type: string, pattern: "^[A-Za-z0-9_-]+$", description: camera name, as in the calibration}
  video: {type: string, minLength: 1, description: video file of this camera}
  calibration: {type: string, minLength: 1, description: calibration file holding this camera}
  ground_truth: {type: string, description: optional ground_truth.parquet of the session}
required: [session, camera, video, calibration]
