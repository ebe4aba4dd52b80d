"""Job set-up for rule scripts: log to the rule's log file, and keep numpy/OpenCV threads
within the rule's ``threads:`` so parallel jobs never oversubscribe the cores.

Failures of a job are reported by one mechanism, the exception hook installed by
:func:`job_setup` (rule scripts need no try/except): an :class:`~spectropol.core.errors.InputError`
prints its message (file, what, fix) on stderr and in the rule's log, without a traceback; any
other exception keeps its traceback, on stderr and in the log.  Python warnings are logged too
(``logging.captureWarnings``).  Either way the script exits with status 1.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import traceback
from collections.abc import Iterator
from types import TracebackType
from typing import Any

from spectropol.core.errors import InputError

_limits: Any = None  # keeps the threadpoolctl limit alive for the job's lifetime


def limit_threads(n: int) -> None:
    """Limit OpenCV and BLAS/OpenMP pools to ``n`` threads (n >= 1).

    OpenCV is not imported for this (1 s of a job's start-up): a loaded cv2 is set directly,
    otherwise ``OPENCV_FOR_THREADS_NUM`` is what OpenCV reads when a later import loads it.
    """
    global _limits
    n = max(1, int(n))
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(n)
    os.environ["OPENCV_FOR_THREADS_NUM"] = str(n)
    if "cv2" in sys.modules:
        sys.modules["cv2"].setNumThreads(n)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return
    _limits = threadpool_limits(limits=n)


def report_failure(
    exc_type: type[BaseException],
    exc: BaseException,
    tb: TracebackType | None,
    logger: logging.Logger | None = None,
    stream: Any = None,
) -> None:
    """Report an exception that ended a job: one message for bad input, a traceback otherwise.

    Parameters
    ----------
    exc_type, exc, tb
        As passed to :data:`sys.excepthook`.
    logger
        Where the report is logged (default: the ``spectropol.job`` logger, which
        :func:`job_setup` sends to the rule's log).
    stream
        The terminal stream (default: ``sys.stderr``).
    """
    logger = logger or logging.getLogger("spectropol.job")
    stream = stream or sys.stderr
    if isinstance(exc, InputError):
        text = f"InputError: {exc}"
        logger.error("%s", text)
    elif isinstance(exc, KeyboardInterrupt):
        text = "interrupted"
        logger.error("%s", text)
    else:
        text = "".join(traceback.format_exception(exc_type, exc, tb)).rstrip()
        logger.error("unexpected error:\n%s", text)
    print(text, file=stream, flush=True)


def job_setup(smk: Any) -> logging.Logger:
    """Set up a rule script's job: its log, warnings, failure reports and thread limits.

    Parameters
    ----------
    smk
        The ``snakemake`` object of the rule script (``log``, ``threads``, ``rule``,
        ``wildcards``).

    Returns
    -------
    logging.Logger
        The rule's logger.  All logging of the job (Python warnings included) goes to
        ``smk.log[0]``; an exception escaping the script is reported by
        :func:`report_failure` there and on stderr, and the script exits with status 1.
    """
    if smk.log:
        logging.basicConfig(
            filename=smk.log[0],
            level=logging.INFO,
            format="%(asctime)s %(levelname)s %(name)s: %(message)s",
            force=True,
        )
    logging.captureWarnings(True)
    sys.excepthook = report_failure
    from spectropol.io.provenance import set_run_config  # noqa: PLC0415

    set_run_config(getattr(smk, "config", None))  # config_sha256 of every store the job writes
    limit_threads(getattr(smk, "threads", 1))
    logger = logging.getLogger(f"spectropol.rule.{smk.rule}")
    logger.info("rule %s, threads %s, wildcards %s", smk.rule, smk.threads, dict(smk.wildcards))
    return logger


@contextlib.contextmanager
def parse_guard(stream: Any = None) -> Iterator[None]:
    """Bad input found while Snakemake parses the workflow: one line, no traceback.

    Wraps the parse-time checks in common.smk (config, session, targets).  An InputError
    inside prints ``InputError: <message>`` on ``stream`` (default stderr) and exits with
    status 1 (SystemExit, which Snakemake does not decorate with the Snakefile's frames);
    other exceptions pass unchanged.
    """
    try:
        yield
    except InputError as exc:
        print(f"InputError: {exc}", file=stream or sys.stderr, flush=True)
        raise SystemExit(1) from None
