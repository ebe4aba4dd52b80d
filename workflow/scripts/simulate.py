"""Rule simulate_session: write the synthetic raw session and its ground truth."""

import logging

from spectropol.synth import simulate_session

if __name__ == "__main__":  # the simulation's worker processes re-import this file
    logging.basicConfig(filename=snakemake.log[0], level=logging.INFO)  # noqa: F821
    sm = snakemake  # noqa: F821
    summary = simulate_session(sm.params.raw_dir, sm.output.truth, sm.params.synthetic, sm.threads)
    logging.info("simulated session: %s", summary)
