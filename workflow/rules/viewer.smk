# viewer stage: a self-contained HTML page per scene (layers, pixel spectra, Stokes values).


rule scene_viewer:
    input:
        stokes=f"{PRODUCTS}/{{scene}}/stokes.zarr",
        reflectance=f"{PRODUCTS}/{{scene}}/reflectance.zarr",
        srgb=f"{PRODUCTS}/{{scene}}/srgb.png",
        srgb_unpolarized=f"{PRODUCTS}/{{scene}}/srgb_unpolarized.png",
    output:
        # linked from the report's scene captions (workflow/report/scene.rst), not embedded
        f"{PRODUCTS}/{{scene}}/viewer.html",
    log:
        "results/logs/scene_viewer/{scene}.log",
    benchmark:
        "results/benchmarks/scene_viewer/{scene}.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("scene_viewer"),
        runtime=lambda wc: runtime_min("scene_viewer"),
    script:
        "../scripts/scene_viewer.py"


PRODUCT_TARGETS.extend(expand(rules.scene_viewer.output[0], scene=PLAN.scenes))
