"""Rule spectral_evaluation: every estimator on the test chart and by leave-one-out."""

from spectropol.pipeline.runtime import job_setup
from spectropol.spectral import evaluate_charts

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
evaluate_charts(
    sm.input.train_patches,
    list(sm.input.cubes),
    sm.input.train_reference,
    sm.input.reference,
    sm.params.settings,
    dict(sm.output.items()),
    patches_csv=sm.input.get("patches"),
    stereo_json=sm.input.get("stereo"),
    truth_zarr=sm.params.truth,
)
