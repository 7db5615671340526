"""The report rendered by a real headless browser (Debian's Chromium), when installed."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

CHROMIUM = Path("/usr/bin/chromium")


@pytest.mark.skipif(not CHROMIUM.exists(), reason="Chromium is not installed (/usr/bin/chromium)")
def test_chromium_renders_the_report(report_dir, tmp_path):
    out, _ = report_dir
    shot = tmp_path / "shot.png"
    command = [
        str(CHROMIUM),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tmp_path / 'profile'}",
        f"--screenshot={shot}",
        "--window-size=1200,3000",
        (out / "report.html").as_uri(),
    ]
    try:
        subprocess.run(command, capture_output=True, timeout=90, check=False)
    except subprocess.TimeoutExpired:
        pytest.fail("Chromium did not render the report within 90 s")
    finally:
        shutil.rmtree(tmp_path / "profile", ignore_errors=True)
    assert shot.exists(), "Chromium wrote no screenshot"
    image = imread(shot)[..., :3]
    assert image.shape[:2] == (3000, 1200)
    # Not blank: many distinct colours (text, table, figures), and the figures loaded:
    # a plot area lies below the table, so the lower half is not uniform either.
    colours = np.unique((image.reshape(-1, 3) * 255).astype(np.uint8), axis=0)
    assert colours.shape[0] > 200
    assert float(image[1500:].std()) > 0.05
