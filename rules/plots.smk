# Reprojection-error analysis per session.


rule plot_reprojection_error:
    input:
        errors="results/{session}/reprojection_errors.parquet",
    output:
        report(
            "results/{session}/plots/reprojection_error.png",
            caption="../workflow/report/reprojection_error.rst",
            category="Reprojection error",
            subcategory="{session}",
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
