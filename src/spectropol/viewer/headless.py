"""Headless Chromium for viewer pages: the rendered DOM, a screenshot, the console messages.

Runs the system browser (Debian ``chromium``; ``SPECTROPOL_CHROMIUM`` names another binary)
once per call with ``--dump-dom`` or ``--screenshot`` and ``--virtual-time-budget`` (the page's
timers and image decodes run to completion in virtual time), no sandbox, no GPU, no network
services, in a fresh profile folder. Console messages (``console.*`` and uncaught errors) come
from the browser log on stderr (``--enable-logging=stderr``), one per ``CONSOLE`` line.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

FLAGS: tuple[str, ...] = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--enable-logging=stderr",
    "--v=0",
)


@dataclass
class BrowserRun:
    """What one headless run gave: stdout (the DOM with ``--dump-dom``), console lines."""

    stdout: str
    console: list[str]


def chromium_path() -> str | None:
    """The Chromium binary (``SPECTROPOL_CHROMIUM``, else chromium on PATH), or None."""
    env = os.environ.get("SPECTROPOL_CHROMIUM")
    if env:
        return env
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def run_page(
    url: str,
    *,
    screenshot: str | Path | None = None,
    window: tuple[int, int] = (1400, 900),
    budget_ms: int = 5000,
    timeout_s: float = 60.0,
) -> BrowserRun:
    """Load ``url`` headless; the rendered DOM, or a PNG screenshot to ``screenshot``.

    Parameters
    ----------
    url
        A ``file://`` URL (query string allowed).
    screenshot
        Where to save a PNG of the window instead of dumping the DOM.
    window
        Window size (width, height) px.
    budget_ms
        Virtual time the page gets before the DOM is dumped or the screenshot taken (ms).
    timeout_s
        Wall-clock limit of the browser process (s).

    Returns
    -------
    BrowserRun
    """
    binary = chromium_path()
    if binary is None:
        raise FileNotFoundError("no chromium binary (install Debian's chromium)")
    with tempfile.TemporaryDirectory(prefix="spectropol-chromium-") as profile:
        cmd = [binary, *FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}"]
        cmd.append(f"--window-size={window[0]},{window[1]}")
        if screenshot is not None:
            cmd += [f"--screenshot={Path(screenshot).resolve()}", "--hide-scrollbars"]
        else:
            cmd.append("--dump-dom")
        cmd.append(url)
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)
    if run.returncode != 0:
        raise RuntimeError(f"chromium exited {run.returncode}: {run.stderr[-2000:]}")
    console = [line for line in run.stderr.splitlines() if ":CONSOLE" in line]
    return BrowserRun(run.stdout, console)
