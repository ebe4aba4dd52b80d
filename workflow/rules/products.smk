# products stage: Stokes, DoLP/AoLP, reflectance and colour per scene (raw/synthetic: from the
# fused cube and M; published: from the database's Data/ TIFFs and Misc/ files).
from spectropol.io.published import data_path, misc_paths
from spectropol.products import product_paths

PRODUCTS = "results/products"


def scene_product_inputs(wildcards):
    """Inputs of one scene: fused cube + M, or the published scene pair + Misc files."""
    if PLAN.source == "published":
        misc = {k: str(v) for k, v in misc_paths(PLAN.raw_dir).items()}
        cams = {c: str(data_path(PLAN.raw_dir, c, wildcards.scene)) for c in CAMERAS}
        return {**cams, **misc}
    return {
        "cube": f"results/cubes/scenes/{wildcards.scene}.zarr",
        "matrix": "results/calibration/spectral/M.csv",
    }


rule scene_products:
    input:
        unpack(scene_product_inputs),
    output:
        stokes=directory(PRODUCTS + "/{scene}/stokes.zarr"),
        reflectance=directory(PRODUCTS + "/{scene}/reflectance.zarr"),
        srgb=PRODUCTS + "/{scene}/srgb.png",
        srgb_unpolarized=PRODUCTS + "/{scene}/srgb_unpolarized.png",
        dolp=PRODUCTS + "/{scene}/dolp.png",
        aolp=PRODUCTS + "/{scene}/aolp.png",
        preview=PRODUCTS + "/{scene}/preview.png",
    log:
        "results/logs/scene_products/{scene}.log",
    threads: 2
    resources:
        mem_mb=2000,
    params:
        products=config.get("products", {}),
        source=PLAN.source,
    script:
        "../scripts/scene_products.py"


for _scene in PLAN.scenes:
    PRODUCT_TARGETS.extend(product_paths(_scene, PRODUCTS).values())
