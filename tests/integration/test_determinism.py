"""Determinism (issue 7, item 6): the same input and configuration give the same bytes.

Every file is compared, the report and its PNG figures and ``analysis.csv``
included. The two runs are separate processes with different ``PYTHONHASHSEED``s, so
an output that depended on the order of a set of strings, on a clock or on an unseeded
generator would differ.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from crowdmocap.simulation import SceneOptions, simulate_trial, write_trial

CONFIGURATIONS = {
    "default": (),
    "paper, one participant too many": ("--method", "paper", "--participants", "6"),
}


def _files(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _assert_same_files(first: Path, second: Path) -> None:
    a, b = _files(first), _files(second)
    assert sorted(a) == sorted(b)
    different = [name for name in a if a[name] != b[name]]
    assert different == [], f"differ between two runs: {different}"


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("trial")
    options = SceneOptions(n_participants=5, duration_s=5.0, frame_rate=60.0)
    write_trial(simulate_trial(options, seed=11), folder / "trial.c3d")
    return folder / "trial.c3d"


def test_simulate_is_deterministic(tmp_path: Path) -> None:
    options = SceneOptions(n_participants=3, duration_s=2.0, frame_rate=60.0)
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        write_trial(simulate_trial(options, seed=4), tmp_path / name / "trial.c3d")
    _assert_same_files(tmp_path / "a", tmp_path / "b")
    assert {"trial.c3d", "trial.truth/scene.json"} <= set(_files(tmp_path / "a"))


@pytest.mark.parametrize("name", list(CONFIGURATIONS))
def test_reconstruct_gives_byte_identical_outputs(name: str, trial: Path, tmp_path: Path) -> None:
    procs = []
    for hash_seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        args = ["reconstruct", str(trial), "--out", str(tmp_path / hash_seed), "-q"]
        procs.append(
            subprocess.Popen(
                [sys.executable, "-m", "crowdmocap", *args, *CONFIGURATIONS[name]],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
            )
        )
    errors = [proc.communicate(timeout=300)[1] for proc in procs]
    assert [proc.returncode for proc in procs] == [0, 0], errors
    written = set(_files(tmp_path / "1"))
    assert {"report.html", "analysis.csv", "summary.json", "labeled.c3d"} <= written
    assert any(n.startswith("figures/") and n.endswith(".png") for n in written)
    _assert_same_files(tmp_path / "1", tmp_path / "2")
