# Persons first: bodies per session x camera (MediaPipe Holistic per person, one streaming pass, one core),
# with each body's hands. Off with bodies.enabled: false (every hand from the palm detector then).


rule extract_bodies:
    input:
        video=video_file,
        videos="results/{session}/videos.json",
    output:
        bodies="results/{session}/bodies/{camera}.parquet",
        hands="results/{session}/body_hands/{camera}.parquet",
    params:
        bodies=config["bodies"],
        code=CODE["bodies"],
    log:
        "logs/extract_bodies/{session}/{camera}.log",
    benchmark:
        "benchmarks/extract_bodies/{session}/{camera}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/extract_bodies.py"


rule identify_persons:
    input:
        bodies=body_files,
        calibrations=calibration_files,
        inputs="results/{session}/inputs.json",
    output:
        persons="results/{session}/persons.parquet",
        wrists="results/{session}/body_wrists.parquet",
    params:
        cameras=lambda wc: cameras_of(wc.session),
        body_identity=config["body_identity"],
        code=CODE["persons"],
    log:
        "logs/identify_persons/{session}.log",
    benchmark:
        "benchmarks/identify_persons/{session}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/identify_persons.py"
