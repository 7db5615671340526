"""Every C3D file of the real corpus in ``../shared/data/c3d`` reads or fails cleanly.

ezc3d and the c3d package are run in subprocesses (a lenient reader can crash the
process on a malformed file); our answer must agree with at least one library that
reads the file, on points, frames and frame rate. Samples are compared with the c3d
package on every file it reads.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from crowdmocap.errors import InvalidFileError
from crowdmocap.io import TruncatedDataWarning, UnitsWarning, read_c3d

PROBE = Path(__file__).with_name("library_probe.py")

#: Files where a library is known to be wrong, with our answer and why.
KNOWN: dict[str, tuple[int, int, str]] = {
    # The header and POINT:LABELS say 11 points and 152 frames, and 11 points fill the
    # data block exactly; ezc3d follows POINT:USED = 12 and reads 145 misaligned frames.
    "kyowadengyo.c3d": (11, 152, "ezc3d follows POINT:USED against the file size"),
}
#: c3d package's validity differs: it casts residual words like 1.7e38 to int32 (-2**31).
C3D_RESIDUAL_OVERFLOW = {"admarche2.c3d", "marche281.c3d"}


def _probe(library: str, paths: list[str]) -> dict[str, dict[str, object]]:
    """Run the library on every file, restarting after a crash."""
    answers: dict[str, dict[str, object]] = {}
    todo = list(paths)
    while todo:
        done = subprocess.run(
            [sys.executable, str(PROBE), library, *todo],
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
        for line in done.stdout.splitlines():
            answer = json.loads(line)
            answers[str(answer["path"])] = answer
        remaining = [p for p in todo if p not in answers]
        if remaining:  # the process died on remaining[0]
            answers[remaining[0]] = {"error": f"process died ({done.returncode})"}
            remaining = remaining[1:]
        todo = remaining
    return answers


@pytest.fixture(scope="module")
def corpus(shared_data: Path) -> list[Path]:
    files = sorted(p for p in (shared_data / "c3d").rglob("*") if p.suffix.lower() == ".c3d")
    if not files:
        pytest.skip("no C3D files in the shared corpus")
    return files


def _read(path: Path) -> object:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnitsWarning)
        warnings.simplefilter("ignore", TruncatedDataWarning)
        try:
            return read_c3d(path)
        except InvalidFileError as exc:
            return exc


def _agrees(ours: object, answer: dict[str, object]) -> bool:
    return (
        "error" not in answer
        and (ours.n_points, ours.n_frames) == (answer["n_points"], answer["n_frames"])  # type: ignore[attr-defined]
        and bool(np.isclose(ours.frame_rate, float(answer["frame_rate"]), rtol=1e-6))  # type: ignore[attr-defined, arg-type]
    )


@pytest.mark.shared
def test_corpus_reads_or_fails_cleanly(corpus: list[Path]) -> None:
    ours = {str(path): _read(path) for path in corpus}  # any other exception fails here
    c3d_answers = _probe("c3d", list(ours))
    # ezc3d is slow on files with many analog channels: ask it only where c3d does not
    # settle the question (it refuses the file, or disagrees with us).
    doubtful = [p for p, r in ours.items() if not _agrees(r, c3d_answers[p])]
    ezc3d_answers = _probe("ezc3d", doubtful) if doubtful else {}
    n_read, disagreements, missed = 0, [], []
    for path, result in ours.items():
        name = Path(path).name
        answers = [c3d_answers[path], ezc3d_answers.get(path, {"error": "not asked"})]
        readable = [a for a in answers if "error" not in a]
        if isinstance(result, InvalidFileError):
            assert "\n" not in str(result)
            if readable:
                missed.append(name)
            continue
        n_read += 1
        if name in KNOWN:
            assert (result.n_points, result.n_frames) == KNOWN[name][:2], name
            continue
        if readable and not any(_agrees(result, a) for a in readable):
            disagreements.append((name, result.n_points, result.n_frames, readable))
    assert not missed, f"files a library reads but we refuse: {missed}"
    assert not disagreements, disagreements
    assert n_read >= 142


@pytest.mark.shared
def test_corpus_samples_match_c3d_package(corpus: list[Path], tmp_path: Path) -> None:
    """Compare every valid sample with the c3d package (run in a subprocess)."""
    script = tmp_path / "dump.py"
    script.write_text(
        "import sys, warnings, numpy as np, c3d\n"
        "warnings.simplefilter('ignore')\n"
        "for k, path in enumerate(sys.argv[2:]):\n"
        "    try:\n"
        "        with open(path, 'rb') as h:\n"
        "            r = c3d.Reader(h)\n"
        "            f = [p[:, :4].copy() for _, p, _ in r.read_frames(copy=False)]\n"
        "        np.save(f'{sys.argv[1]}/{k}.npy', np.stack(f) if f else np.zeros((0, 0, 4)))\n"
        "    except Exception:\n"
        "        pass\n"
    )
    subprocess.run(
        [sys.executable, str(script), str(tmp_path), *map(str, corpus)],
        capture_output=True,
        timeout=300,
        check=False,
    )
    compared = 0
    for k, path in enumerate(corpus):
        dump = tmp_path / f"{k}.npy"
        ours = _read(path)
        if not dump.exists() or isinstance(ours, InvalidFileError) or ours.n_points == 0:
            continue
        theirs = np.load(dump)
        if theirs.shape[:2] != (ours.n_frames, ours.n_points):
            continue  # the c3d package stopped early; counts are checked above
        xyz = theirs[..., :3].astype(np.float64)
        valid = (theirs[..., 3] >= 0) & np.isfinite(xyz).all(-1) & (xyz != 0).any(-1)
        dense = ours.dense()
        mine = ~np.isnan(dense[..., 0])
        if path.name in C3D_RESIDUAL_OVERFLOW:
            assert (mine | ~valid).all()
        else:
            np.testing.assert_array_equal(mine, valid, err_msg=path.name)
        both = mine & valid
        factor = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}[ours.units]
        np.testing.assert_allclose(
            dense[both], xyz[both] * factor, rtol=2e-6, atol=1e-9, err_msg=path.name
        )
        compared += 1
    assert compared >= 100
