"""Rule scene_products: one scene's Stokes, reflectance and colour products."""

import logging

from spectropol.io.provenance import annotate_store
from spectropol.pipeline.runtime import job_setup
from spectropol.products import build_scene_products

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
summary = build_scene_products(
    dict(sm.input.items()),
    dict(sm.output.items()),
    sm.params.products,
    sm.params.source,
    sm.wildcards.scene,
    sm.params.spectral_intensity,
    sm.threads,
    sm.params.storage,
)
for store in (sm.output.stokes, sm.output.reflectance):
    annotate_store(store)
logging.info("scene %s: %s", sm.wildcards.scene, summary)
