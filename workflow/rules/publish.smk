# publish stage: a self-contained release folder (products, calibration, catalog, provenance,
# and the database exported in the published layout).


rule publish_release:
    input:
        products=PRODUCT_TARGETS,
        calibration=list(release_calibration().values()),
        fused=list(release_fused().values()),
        matrix=[] if PLAN.source == "published" else [f"{CALIBRATION}/spectral/M.csv"],
    output:
        directory(RELEASE),
    log:
        "results/logs/publish_release.log",
    benchmark:
        "results/benchmarks/publish_release/publish_release.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("publish_release"),
        runtime=lambda wc: runtime_min("publish_release"),
    params:
        scenes=PLAN.scenes,
        calibration=release_calibration(),
        fused=release_fused(),
        left=PLAN.rig["left"],
        # ENVI copies of the reflectance cubes in the release (products.envi_release)
        envi=config.get("products", {}).get("envi_release", False),
        repo=workflow.basedir,
    script:
        "../scripts/publish_release.py"


rule publish:
    input:
        RELEASE,
