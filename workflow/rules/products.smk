# products stage: Stokes, DoLP/AoLP, reflectance and colour per scene (raw/synthetic: from the
# fused cube and M; published: from the database's Data/ TIFFs and Misc/ files).
from spectropol.io.paths import product_paths
from spectropol.pipeline.inputs import scene_inputs

PRODUCTS = str(RESULTS.products)
SCENE_FILES = product_paths("{scene}", PRODUCTS)  # output patterns, keyed by product


rule scene_products:
    input:
        unpack(lambda wc: scene_inputs(PLAN, wc.scene)),
    output:
        stokes=directory(SCENE_FILES["stokes"]),
        reflectance=directory(SCENE_FILES["reflectance"]),
        srgb=SCENE_FILES["srgb"],
        srgb_unpolarized=SCENE_FILES["srgb_unpolarized"],
        dolp=SCENE_FILES["dolp"],
        aolp=SCENE_FILES["aolp"],
        preview=SCENE_FILES["preview"],
        srgb_diffuse=SCENE_FILES["srgb_diffuse"],
        specular=SCENE_FILES["specular"],
    log:
        "results/logs/scene_products/{scene}.log",
    benchmark:
        "results/benchmarks/scene_products/{scene}.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 2
    resources:
        mem_mb=lambda wc: mem_mb("scene_products"),
        runtime=lambda wc: runtime_min("scene_products"),
    params:
        # intensity, recipe, illuminant, tile_rows, min_s0 (see config/README.md)
        products=config.get("products", {}),
        source=PLAN.source,
        spectral_intensity=config.get("spectral", {}).get("intensity"),
        # reflectance_sources: the sources reflectance.zarr stores as cubes
        storage=config.get("storage", {}),
    script:
        "../scripts/scene_products.py"


PRODUCT_TARGETS.extend(
    p for s in PLAN.scenes for p in product_paths(s, PRODUCTS).values()
)
