# simulate stage: the synthetic rig writes a raw session (contract layout) and its truth.
SIMULATE_OUTPUTS = []

if PLAN.source == "synthetic":
    SIMULATE_OUTPUTS = (
        PLAN.raw_frames()
        + [PLAN.reference(c) for c in PLAN.charts]
        + [PLAN.patches(c) for c in PLAN.charts]
    )

    rule simulate_session:
        output:
            SIMULATE_OUTPUTS,
            rig=f"{SYNTHETIC_RAW}/rig.yaml",
            truth=directory(SYNTHETIC_TRUTH),
        log:
            "results/logs/simulate_session.log",
        benchmark:
            "results/benchmarks/simulate_session/simulate_session.tsv"
        conda:
            "../envs/spectropol.yaml"
        threads: 2
        resources:
            mem_mb=lambda wc: mem_mb("simulate_session"),
            runtime=lambda wc: runtime_min("simulate_session"),
        params:
            raw_dir=lambda wc, output: os.path.dirname(output.rig),
            synthetic=config.get("synthetic", {}),
        script:
            "../scripts/simulate.py"


rule simulate:
    input:
        SIMULATE_OUTPUTS
        + (
            [f"{SYNTHETIC_RAW}/rig.yaml", SYNTHETIC_TRUTH]
            if PLAN.source == "synthetic"
            else []
        ),
