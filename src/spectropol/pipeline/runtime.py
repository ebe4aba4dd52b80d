"""Job set-up for rule scripts: log to the rule's log file, and keep numpy/OpenCV threads
within the rule's ``threads:`` so parallel jobs never oversubscribe the cores."""

from __future__ import annotations

import logging
import os
from typing import Any

_limits: Any = None  # keeps the threadpoolctl limit alive for the job's lifetime


def limit_threads(n: int) -> None:
    """Limit OpenCV and BLAS/OpenMP pools to ``n`` threads (n >= 1)."""
    global _limits
    n = max(1, int(n))
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(n)
    import cv2

    cv2.setNumThreads(n)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return
    _limits = threadpool_limits(limits=n)


def job_setup(smk: Any) -> logging.Logger:
    """Configure logging to ``smk.log[0]`` and thread limits to ``smk.threads``; return a logger."""
    if smk.log:
        logging.basicConfig(
            filename=smk.log[0],
            level=logging.INFO,
            format="%(asctime)s %(levelname)s %(name)s: %(message)s",
            force=True,
        )
    limit_threads(getattr(smk, "threads", 1))
    logger = logging.getLogger(f"spectropol.rule.{smk.rule}")
    logger.info("rule %s, threads %s, wildcards %s", smk.rule, smk.threads, dict(smk.wildcards))
    return logger
