# simulate stage: the synthetic rig writes a raw session (contract layout) and its truth, one job
# per piece: rig facts, dark and white frames per camera, checkerboard view, chart, scene.
# params hold only the config a piece depends on (rig_config, frame counts of the flats), never
# the scene list, so adding a scene simulates that scene alone.
from spectropol.synth import rig_config

SIMULATE_OUTPUTS = []

if PLAN.source == "synthetic":
    SIM_RIG = rig_config(config.get("synthetic", {}))
    SIMULATE_OUTPUTS = (
        PLAN.raw_frames()
        + [PLAN.reference(c) for c in PLAN.charts]
        + [PLAN.patches(c) for c in PLAN.charts]
        + [f"{SYNTHETIC_RAW}/rig.yaml", f"{SYNTHETIC_TRUTH}/checkerboard.json"]
        + [f"{SYNTHETIC_TRUTH}/{n}" for n in ("rig.json", "rig.zarr")]
        + [f"{SYNTHETIC_TRUTH}/charts/{c}.zarr" for c in PLAN.charts]
        + [f"{SYNTHETIC_TRUTH}/scenes/{s}.zarr" for s in PLAN.scenes]
    )

    rule simulate_rig:
        output:
            rig=f"{SYNTHETIC_RAW}/rig.yaml",
            json=f"{SYNTHETIC_TRUTH}/rig.json",
            zarr=directory(f"{SYNTHETIC_TRUTH}/rig.zarr"),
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
            raw_dir=lambda wc, output: output_root(output.rig, 1),
            truth_dir=lambda wc, output: output_root(output.json, 1),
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
                    f"{SYNTHETIC_RAW}/{FLAT}/{{camera}}/{os.path.basename(p)}"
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
                raw_dir=lambda wc, output: output_root(output[0], 3),
                kind=FLAT,
                synthetic=dict(SIM_RIG, **{f"n_{FLAT}": len(FLAT_FRAMES[CAMERAS[0]])}),
            script:
                "../scripts/simulate_flat.py"

    rule simulate_checkerboard:
        output:
            frames=expand(
                f"{SYNTHETIC_RAW}/checkerboard/{{camera}}/{{{{view}}}}.tif",
                camera=CAMERAS,
            ),
            truth=f"{SYNTHETIC_TRUTH}/checkerboard/{{view}}.json",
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
            raw_dir=lambda wc, output: output_root(output.frames[0], 3),
            truth_dir=lambda wc, output: output_root(output.truth, 2),
            synthetic=SIM_RIG,
        script:
            "../scripts/simulate_checkerboard.py"

    rule simulate_checkerboard_truth:
        input:
            expand(
                f"{SYNTHETIC_TRUTH}/checkerboard/{{view}}.json", view=PLAN.checkerboard
            ),
        output:
            f"{SYNTHETIC_TRUTH}/checkerboard.json",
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
        ("charts", ["reference.csv", "patches.csv"]),
        ("scenes", []),
    ):

        rule:
            name:
                f"simulate_{KIND[:-1]}"
            output:
                expand(
                    f"{SYNTHETIC_RAW}/{KIND}/{{{{name}}}}/{{camera}}.tif",
                    camera=CAMERAS,
                ),
                [f"{SYNTHETIC_RAW}/{KIND}/{{name}}/{t}" for t in TABLES],
                truth=directory(f"{SYNTHETIC_TRUTH}/{KIND}/{{name}}.zarr"),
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
                raw_dir=lambda wc, output: output_root(output[0], 3),
                truth_dir=lambda wc, output: output_root(output.truth, 2),
                kind=KIND,
                synthetic=SIM_RIG,
            script:
                "../scripts/simulate_capture.py"


SIMULATE_TARGETS += SIMULATE_OUTPUTS


rule simulate:
    input:
        SIMULATE_TARGETS,
