"""Headless-Chromium check of a viewer page (:mod:`millipcd.viewer`): what it drew, for tests."""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--use-angle=swiftshader", "--enable-unsafe-swiftshader",  # software WebGL without a GPU
                  "--hide-scrollbars", "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000"]
_CONSOLE_ERROR_WORDS = ("Uncaught", "Error", "INVALID", "WebGL:")


def browser_check(html_path, screenshot=None, size=(1400, 800), fragment: str = "", browser: str = "chromium",
                  timeout: float = 120.0) -> dict:
    """Load a viewer page in headless Chromium and report what it drew (for tests; needs ``browser`` on PATH).

    Returns ``{"status", "points_drawn", "lit_pixels", "errors" (in-page count), "error_text",
    "console_errors" (console lines that look like errors), "screenshot_lit_fraction" (share of the
    screenshot's canvas area right of the panel that is not background; None without ``screenshot``),
    "attributes" (every ``data-*`` attribute of ``<body>``, e.g. "camera")}``.
    ``fragment``: start options after ``#`` in the URL ("overlay", "cloud", comma-separated).
    """
    import re
    import shutil
    import subprocess
    import tempfile

    exe = shutil.which(browser)
    if exe is None:
        raise FileNotFoundError(f"{browser}: not on PATH")
    html_path = Path(html_path).resolve()
    with tempfile.TemporaryDirectory(prefix="millipcd-chromium-") as profile:
        cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
               "--dump-dom"]
        if screenshot is not None:
            cmd.append(f"--screenshot={Path(screenshot).resolve()}")
        proc = subprocess.run(cmd + [html_path.as_uri() + (f"#{fragment}" if fragment else "")], capture_output=True, text=True, timeout=timeout)
    body = re.search(r"<body([^>]*)>", proc.stdout)
    attrs = dict(re.findall(r'data-([a-z0-9-]+)="([^"]*)"', body.group(1))) if body else {}
    console = [line for line in proc.stderr.splitlines() if ":CONSOLE" in line]
    report = {"status": attrs.get("status"), "points_drawn": int(attrs.get("points-drawn", -1)),
              "lit_pixels": int(attrs.get("lit-pixels", -1)), "errors": int(attrs.get("errors", -1)),
              "error_text": html.unescape(attrs.get("error-text", "")),
              "console_errors": [line for line in console if any(w in line for w in _CONSOLE_ERROR_WORDS)],
              "screenshot_lit_fraction": None, "attributes": attrs}
    if screenshot is not None and Path(screenshot).exists():
        from matplotlib.image import imread

        rgb = imread(screenshot)[..., :3]
        area = rgb[:, int(0.3 * rgb.shape[1]):]  # right of the control panel
        bg = area[-1, -1]  # the bottom-right corner is background
        report["screenshot_lit_fraction"] = float((np.abs(area - bg).sum(-1) > 0.05).mean())
    return report
