# depth stage: Z (mm) per scene from the fused disparity and the stereo calibration, and a
# coloured point cloud (not in published mode: the database has no disparity).


rule scene_depth:
    input:
        cube="results/cubes/scenes/{scene}.zarr",
        stereo=f"{CALIBRATION}/stereo.json",
        srgb=f"{PRODUCTS}/{{scene}}/srgb.png",
    output:
        depth=directory(f"{PRODUCTS}/{{scene}}/depth.zarr"),
        points=f"{PRODUCTS}/{{scene}}/points.ply",
    log:
        "results/logs/scene_depth/{scene}.log",
    benchmark:
        "results/benchmarks/scene_depth/{scene}.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("scene_depth"),
        runtime=lambda wc: runtime_min("scene_depth"),
    script:
        "../scripts/scene_depth.py"


if PLAN.source != "published":
    PRODUCT_TARGETS.extend(
        p for s in PLAN.scenes for p in expand(rules.scene_depth.output, scene=s)
    )
