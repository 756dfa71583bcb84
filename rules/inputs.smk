# Cheap checks of every session's videos and calibrations, before MediaPipe runs.


rule check_inputs:
    input:
        videos=lambda wc: list(session_rows(wc.session)["video"]),
        calibrations=calibration_files,
    output:
        "results/{session}/inputs.json",
    params:
        cameras=lambda wc: cameras_of(wc.session),
        inputs=config["inputs"],
        code=CODE["inputs"],
    log:
        "logs/check_inputs/{session}.log",
    benchmark:
        "benchmarks/check_inputs/{session}.tsv"
    localrule: True  # seconds of header reads: not worth a cluster job
    threads: 1
    script:
        "../scripts/check_inputs.py"
