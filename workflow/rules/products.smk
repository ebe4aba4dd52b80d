# products stage: Stokes, DoLP/AoLP, reflectance and colour per scene (raw/synthetic: from the
# fused cube and M; published: from the database's Data/ TIFFs and Misc/ files).
from spectropol.products import product_paths, scene_inputs

PRODUCTS = "results/products"


rule scene_products:
    input:
        unpack(lambda wc: scene_inputs(PLAN, wc.scene)),
    output:
        stokes=directory(f"{PRODUCTS}/{{scene}}/stokes.zarr"),
        reflectance=directory(f"{PRODUCTS}/{{scene}}/reflectance.zarr"),
        srgb=report(
            f"{PRODUCTS}/{{scene}}/srgb.png",
            caption="../report/scene.rst",
            category="Scenes",
            subcategory="{scene}",
        ),
        srgb_unpolarized=f"{PRODUCTS}/{{scene}}/srgb_unpolarized.png",
        dolp=report(
            f"{PRODUCTS}/{{scene}}/dolp.png",
            caption="../report/scene.rst",
            category="Scenes",
            subcategory="{scene}",
        ),
        aolp=report(
            f"{PRODUCTS}/{{scene}}/aolp.png",
            caption="../report/scene.rst",
            category="Scenes",
            subcategory="{scene}",
        ),
        preview=report(
            f"{PRODUCTS}/{{scene}}/preview.png",
            caption="../report/scene.rst",
            category="Scenes",
            subcategory="{scene}",
        ),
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
    script:
        "../scripts/scene_products.py"


PRODUCT_TARGETS.extend(
    p for s in PLAN.scenes for p in product_paths(s, PRODUCTS).values()
)
