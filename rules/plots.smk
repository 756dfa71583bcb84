# Figures per session, each in the Snakemake report (snakemake --report report.html) under its session.


report: "../workflow/report/workflow.rst"


rule plot_reprojection_error:
    input:
        errors="results/{session}/reprojection_errors.parquet",
    output:
        report(
            "results/{session}/plots/reprojection_error.png",
            caption="../workflow/report/reprojection_error.rst",
            category="{session}",
            subcategory="Reprojection error",
        ),
    params:
        cameras=lambda wc: cameras_of(wc.session),
        code=CODE["plots"],
    log:
        "logs/plot_reprojection_error/{session}.log",
    benchmark:
        "benchmarks/plot_reprojection_error/{session}.tsv"
    threads: 1
    script:
        "../scripts/plot_reprojection_error.py"


rule plot_hands:
    input:
        tracks="results/{session}/tracks.parquet",
        hands3d="results/{session}/hands3d.parquet",
        landmarks=landmark_files,
    output:
        timeline=report(
            "results/{session}/plots/track_timeline.png",
            caption="../workflow/report/track_timeline.rst",
            category="{session}",
            subcategory="Hand tracks",
        ),
        wrists=report(
            "results/{session}/plots/wrist_trajectories.png",
            caption="../workflow/report/wrist_trajectories.rst",
            category="{session}",
            subcategory="Wrist trajectories",
        ),
        bones=report(
            "results/{session}/plots/bone_lengths.png",
            caption="../workflow/report/bone_lengths.rst",
            category="{session}",
            subcategory="Bone lengths",
        ),
    params:
        code=CODE["plots"],
    log:
        "logs/plot_hands/{session}.log",
    benchmark:
        "benchmarks/plot_hands/{session}.tsv"
    threads: 1
    script:
        "../scripts/plot_hands.py"


# Only with calibration.refine on: the refinement report's drift section as a figure.
rule plot_calibration_refinement:
    input:
        report="results/{session}/calibration_refinement.json",
    output:
        report(
            "results/{session}/plots/calibration_refinement.png",
            caption="../workflow/report/calibration_refinement.rst",
            category="{session}",
            subcategory="Calibration refinement",
        ),
    params:
        code=CODE["plots"],
    log:
        "logs/plot_calibration_refinement/{session}.log",
    benchmark:
        "benchmarks/plot_calibration_refinement/{session}.tsv"
    threads: 1
    script:
        "../scripts/plot_calibration_refinement.py"
