# simulate stage: the synthetic rig writes a raw session (contract layout) and its truth, one job
# per piece: rig facts, dark and white frames per camera, checkerboard view, chart, scene.
# params hold only the config a piece depends on (rig_config, frame counts of the flats), never
# the scene list, so adding a scene simulates that scene alone.  Paths: spectropol.io.paths.
from pathlib import Path

from spectropol.io.paths import RawLayout, TruthLayout
from spectropol.pipeline.inputs import root_param

REL_RAW, REL_TRUTH = RawLayout(""), TruthLayout("")

SIMULATE_OUTPUTS = []

if PLAN.source == "synthetic":
    from spectropol.synth import rig_config

    SIM_RIG = rig_config(config.get("synthetic", {}))
    RAW = RESULTS.synthetic_raw
    TRUTH = RESULTS.synthetic_truth
    SIMULATE_OUTPUTS = (
        PLAN.raw_frames()
        + [PLAN.reference(c) for c in PLAN.charts]
        + [PLAN.patches(c) for c in PLAN.charts]
        + [
            str(p)
            for p in (RAW.rig, TRUTH.checkerboard, TRUTH.rig_json, TRUTH.rig_zarr)
        ]
        + [str(TRUTH.capture("charts", c)) for c in PLAN.charts]
        + [str(TRUTH.capture("scenes", s)) for s in PLAN.scenes]
    )

    rule simulate_rig:
        output:
            rig=str(RAW.rig),
            json=str(TRUTH.rig_json),
            zarr=directory(str(TRUTH.rig_zarr)),
        log:
            "results/logs/simulate_rig.log",
        benchmark:
            "results/benchmarks/simulate_rig/simulate_rig.tsv"
        conda:
            "../envs/spectropol.yaml"
        threads: 1
        resources:
            mem_mb=lambda wc: mem_mb("simulate_rig"),
            runtime=lambda wc: runtime_min("simulate_rig"),
        params:
            raw_dir=root_param("rig", REL_RAW.rig),
            truth_dir=root_param("json", REL_TRUTH.rig_json),
            synthetic=SIM_RIG,
        script:
            "../scripts/simulate_rig.py"

    # dark and white: one rule each (their frame names and counts differ), one job per camera
    for FLAT, FLAT_FRAMES in (("dark", PLAN.dark), ("white", PLAN.white)):

        rule:
            name:
                f"simulate_{FLAT}"
            output:
                [
                    str(RAW.flat(FLAT, "{camera}", Path(p).stem))
                    for p in FLAT_FRAMES[CAMERAS[0]]
                ],
            log:
                f"results/logs/simulate_{FLAT}/{{camera}}.log",
            benchmark:
                f"results/benchmarks/simulate_{FLAT}/{{camera}}.tsv"
            conda:
                "../envs/spectropol.yaml"
            threads: 1
            resources:
                mem_mb=mem_mb(f"simulate_{FLAT}"),
                runtime=runtime_min(f"simulate_{FLAT}"),
            params:
                raw_dir=root_param(0, REL_RAW.flat(FLAT, "camera", "name")),
                kind=FLAT,
                synthetic=dict(SIM_RIG, **{f"n_{FLAT}": len(FLAT_FRAMES[CAMERAS[0]])}),
            script:
                "../scripts/simulate_flat.py"

    rule simulate_checkerboard:
        output:
            frames=[str(RAW.frame("checkerboard", "{view}", cam)) for cam in CAMERAS],
            truth=str(TRUTH.checkerboard_view("{view}")),
        log:
            "results/logs/simulate_checkerboard/{view}.log",
        benchmark:
            "results/benchmarks/simulate_checkerboard/{view}.tsv"
        wildcard_constraints:
            view="[A-Za-z0-9][A-Za-z0-9_]*",
        conda:
            "../envs/spectropol.yaml"
        threads: 1
        resources:
            mem_mb=lambda wc: mem_mb("simulate_checkerboard"),
            runtime=lambda wc: runtime_min("simulate_checkerboard"),
        params:
            raw_dir=root_param(
                "frames", REL_RAW.frame("checkerboard", "view", "camera")
            ),
            truth_dir=root_param("truth", REL_TRUTH.checkerboard_view("view")),
            synthetic=SIM_RIG,
        script:
            "../scripts/simulate_checkerboard.py"

    rule simulate_checkerboard_truth:
        input:
            [str(TRUTH.checkerboard_view(v)) for v in PLAN.checkerboard],
        output:
            str(TRUTH.checkerboard),
        log:
            "results/logs/simulate_checkerboard_truth.log",
        benchmark:
            "results/benchmarks/simulate_checkerboard_truth/simulate_checkerboard_truth.tsv"
        conda:
            "../envs/spectropol.yaml"
        threads: 1
        resources:
            mem_mb=lambda wc: mem_mb("simulate_checkerboard_truth"),
            runtime=lambda wc: runtime_min("simulate_checkerboard_truth"),
        script:
            "../scripts/simulate_checkerboard_truth.py"

    # charts and scenes: one rule each (a chart also writes reference.csv and patches.csv)
    for KIND, TABLES in (
        ("charts", [RawLayout.reference, RawLayout.patches]),
        ("scenes", []),
    ):

        rule:
            name:
                f"simulate_{KIND[:-1]}"
            output:
                [str(RAW.frame(KIND, "{name}", cam)) for cam in CAMERAS],
                [str(TABLE(RAW, "{name}")) for TABLE in TABLES],
                truth=directory(str(TRUTH.capture(KIND, "{name}"))),
            log:
                f"results/logs/simulate_{KIND[:-1]}/{{name}}.log",
            benchmark:
                f"results/benchmarks/simulate_{KIND[:-1]}/{{name}}.tsv"
            conda:
                "../envs/spectropol.yaml"
            threads: 1
            resources:
                mem_mb=mem_mb(f"simulate_{KIND[:-1]}"),
                runtime=runtime_min(f"simulate_{KIND[:-1]}"),
            params:
                raw_dir=root_param(0, REL_RAW.frame(KIND, "name", "camera")),
                truth_dir=root_param("truth", REL_TRUTH.capture(KIND, "name")),
                kind=KIND,
                synthetic=SIM_RIG,
            script:
                "../scripts/simulate_capture.py"


SIMULATE_TARGETS += SIMULATE_OUTPUTS


rule simulate:
    input:
        SIMULATE_TARGETS,
