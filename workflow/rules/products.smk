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
        srgb=f"{PRODUCTS}/{{scene}}/srgb.png",
        srgb_unpolarized=f"{PRODUCTS}/{{scene}}/srgb_unpolarized.png",
        dolp=f"{PRODUCTS}/{{scene}}/dolp.png",
        aolp=f"{PRODUCTS}/{{scene}}/aolp.png",
        preview=f"{PRODUCTS}/{{scene}}/preview.png",
    log:
        "results/logs/scene_products/{scene}.log",
    threads: 2
    resources:
        mem_mb=2000,
    params:
        products=config.get("products", {}),
        source=PLAN.source,
        spectral_intensity=config.get("spectral", {}).get("intensity"),
    script:
        "../scripts/scene_products.py"


PRODUCT_TARGETS.extend(
    p for s in PLAN.scenes for p in product_paths(s, PRODUCTS).values()
)
