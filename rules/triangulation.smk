# Undistortion, confidence-weighted DLT, refinement through the full lens model, filtering; constant bone
# lengths per track, one-view (mono) hands, short gaps, temporal smoothing (hands3d_raw: before smoothing),
# each track's side from its final 3D hands.


rule triangulate_hands:
    input:
        tracks="results/{session}/tracks.parquet",
        landmarks=landmark_files,
        calibrations=calibration_files,
        inputs="results/{session}/inputs.json",
        refined_calibration=refined_calibration_file,
        wrists=body_wrists_file,
    output:
        hands3d="results/{session}/hands3d.parquet",
        raw="results/{session}/hands3d_raw.parquet",
        errors="results/{session}/reprojection_errors.parquet",
    params:
        cameras=lambda wc: cameras_of(wc.session),
        triangulation=config["triangulation"],
        filtering=config["filtering"],
        bones=config["bones"],
        mono=config["mono"],
        interpolation=config["interpolation"],
        smoothing=config["smoothing"],
        sides=config["sides"],
        code=CODE["triangulation"],
    log:
        "logs/triangulate_hands/{session}.log",
    benchmark:
        "benchmarks/triangulate_hands/{session}.tsv"
    threads: 1
    resources:
        mem_mb=memory_mb("triangulate_hands"),
    script:
        "../scripts/triangulate_hands.py"
