# 2D hand landmarks per session x camera (MediaPipe Hands, one streaming pass, one core).


rule extract_landmarks:
    input:
        video=video_file,
        inputs="results/{session}/inputs.json",
    output:
        "results/{session}/landmarks/{camera}.parquet",
    params:
        landmarks=config["landmarks"],
        code=CODE["landmarks"],
    log:
        "logs/extract_landmarks/{session}/{camera}.log",
    benchmark:
        "benchmarks/extract_landmarks/{session}/{camera}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/extract_landmarks.py"
