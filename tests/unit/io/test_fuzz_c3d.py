"""Fuzz the C3D header and parameter parsing with mutated files (bounded).

``CROWDMOCAP_FUZZ_EXAMPLES`` sets the number of examples (default 200); ``make fuzz``
runs many more and sets ``CROWDMOCAP_FUZZ_SAVE=1``, which saves every input that breaks
the rule into ``fuzz_regressions/`` beside this file (named by its sha256), where
:func:`test_regressions_read_or_fail_cleanly` replays it in every ``make test``. Every
mutated file must read or raise InvalidFileError.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from io_builders import make_capture

from crowdmocap.data import Capture
from crowdmocap.errors import InvalidFileError
from crowdmocap.io import read_capture, write_c3d
from crowdmocap.io.c3d_reader import read_c3d_layout

EXAMPLES = int(os.environ.get("CROWDMOCAP_FUZZ_EXAMPLES", "200"))
SAVE = os.environ.get("CROWDMOCAP_FUZZ_SAVE") == "1"
REGRESSIONS = Path(__file__).resolve().parent / "fuzz_regressions"
REPO = Path(__file__).resolve().parents[3]
SHARED_C3D = REPO.parent / "shared" / "data" / "c3d"
#: Small real files of different encodings (Intel float/int, DEC, MIPS, many labels).
REAL = (
    "c3d_org_samples/sample_01/Eb015pi.c3d",
    "c3d_org_samples/sample_01/Eb015vr.c3d",
    "c3d_org_samples/sample_01/Eb015si.c3d",
    "btkdata/C3DSamples/others/MyCube.c3d",
)


def _seeds() -> list[bytes]:
    seeds = [SHARED_C3D / name for name in REAL]
    found = [p.read_bytes() for p in seeds if p.is_file() and p.stat().st_size < 200_000]
    if found:
        return found
    # No shared data: a file of our own.
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "seed.c3d"
        capture = make_capture(np.random.default_rng(0), n_points=8, n_frames=30)
        write_c3d(path, capture)
        return [path.read_bytes()]


SEEDS = _seeds()


def _metadata_end(data: bytes) -> int:
    """Bytes before the data block (header and parameters), at least 512."""
    return max(512, min(len(data), (int.from_bytes(data[16:18], "little") - 1) * 512))


@st.composite
def mutated(draw: st.DrawFn) -> bytes:
    data = bytearray(draw(st.sampled_from(SEEDS)))
    end = _metadata_end(bytes(data))
    for _ in range(draw(st.integers(1, 8))):
        where = draw(st.one_of(st.integers(0, 31), st.integers(0, end - 1)))
        data[where] = draw(st.integers(0, 255))
    if draw(st.booleans()) and draw(st.integers(0, 9)) == 0:
        data = data[: draw(st.integers(0, len(data)))]
    return bytes(data)


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize="CROWDMOCAP_FUZZ_EXAMPLES" not in os.environ,  # long runs explore anew
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=mutated())
def test_mutated_files_read_or_fail_cleanly(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "fuzz.c3d"
    path.write_bytes(data)
    try:
        _reads_or_fails_cleanly(path)
    except BaseException:
        if SAVE:  # make fuzz: keep the input as a regression file
            REGRESSIONS.mkdir(exist_ok=True)
            name = hashlib.sha256(data).hexdigest()[:16] + ".c3d"
            (REGRESSIONS / name).write_bytes(data)
        raise


@pytest.mark.parametrize(
    "path", sorted(REGRESSIONS.glob("*.c3d")) if REGRESSIONS.is_dir() else [], ids=str
)
def test_regressions_read_or_fail_cleanly(path: Path) -> None:
    _reads_or_fails_cleanly(path)


def _reads_or_fails_cleanly(path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            result: Capture | InvalidFileError = read_capture(path)
        except InvalidFileError as exc:
            result = exc
        if isinstance(result, InvalidFileError):
            assert "\n" not in str(result)
            return
        assert result.n_points == read_c3d_layout(path).n_points
    assert isinstance(result, Capture)


@pytest.mark.parametrize("seed", range(len(SEEDS)))
def test_seeds_read(tmp_path: Path, seed: int) -> None:
    path = tmp_path / "seed.c3d"
    path.write_bytes(SEEDS[seed])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert read_capture(path).n_frames > 0
