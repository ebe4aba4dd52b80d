"""Rule simulate_session: write the synthetic raw session and its ground truth."""

from spectropol.runtime import job_setup
from spectropol.synth import simulate_session

if __name__ == "__main__":  # the simulation's worker processes re-import this file
    sm = snakemake  # noqa: F821
    log = job_setup(sm)
    summary = simulate_session(sm.params.raw_dir, sm.output.truth, sm.params.synthetic, sm.threads)
    log.info("simulated session: %s", summary)
