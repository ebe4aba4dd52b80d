# simulate stage: the synthetic rig writes a raw session (contract layout) and its truth.
SIMULATE_OUTPUTS = []

if PLAN.source == "synthetic":
    SIMULATE_OUTPUTS = (
        PLAN.raw_frames()
        + [PLAN.reference(c) for c in PLAN.charts]
        + [PLAN.patches(c) for c in PLAN.charts]
        + [f"{SYNTHETIC_RAW}/rig.yaml"]
    )

    rule simulate_session:
        output:
            SIMULATE_OUTPUTS,
            truth=directory(SYNTHETIC_TRUTH),
        log:
            "results/logs/simulate_session.log",
        threads: 2
        resources:
            mem_mb=6000,
        params:
            raw_dir=SYNTHETIC_RAW,
            synthetic=config.get("synthetic", {}),
        script:
            "../scripts/simulate.py"


rule simulate:
    input:
        SIMULATE_OUTPUTS + ([SYNTHETIC_TRUTH] if PLAN.source == "synthetic" else []),
