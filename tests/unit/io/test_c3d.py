"""C3D reading and writing: round trips, units, invalid samples, labels, errors."""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from io_builders import make_capture

from crowdmocap.data import Capture
from crowdmocap.errors import InputNotFoundError, InvalidFileError
from crowdmocap.io import (
    NonFiniteSamplesWarning,
    TruncatedDataWarning,
    UnitsWarning,
    inspect_capture,
    read_c3d,
    read_capture,
    write_c3d,
)
from crowdmocap.io.c3d_layout import decode_dec_float
from crowdmocap.io.c3d_reader import read_c3d_layout


def _expected_samples(capture: Capture, units: str) -> np.ndarray:
    """Samples after a float32 trip through a file in ``units``."""
    factor = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}[units]
    return (capture.samples / factor).astype(np.float32).astype(np.float64) * factor


def _assert_same_fragments(a: Capture, b: Capture) -> None:
    np.testing.assert_array_equal(a.fragment_point, b.fragment_point)
    np.testing.assert_array_equal(a.fragment_start, b.fragment_start)
    np.testing.assert_array_equal(a.fragment_offset, b.fragment_offset)


@pytest.mark.parametrize("units", ["mm", "cm", "m"])
def test_write_read_round_trip(tmp_path: Path, rng: np.random.Generator, units: str) -> None:
    capture = make_capture(rng, first_frame=17, frame_rate=65.0533447265625)
    path = tmp_path / "trial.c3d"
    write_c3d(path, capture, units=units)
    back = read_c3d(path)
    _assert_same_fragments(capture, back)
    np.testing.assert_array_equal(back.samples, _expected_samples(capture, units))
    assert back.labels == capture.labels
    assert back.units == units
    assert back.first_frame == 17
    assert back.frame_rate == pytest.approx(65.0533447265625, rel=1e-7)
    assert back.n_frames == capture.n_frames
    assert back.software == "crowdmocap"


def test_units_override_converts(tmp_path: Path, rng: np.random.Generator) -> None:
    capture = make_capture(rng)
    path = tmp_path / "trial.c3d"
    write_c3d(path, capture, units="mm")
    as_cm = read_c3d(path, units="cm")
    assert as_cm.units == "cm"
    np.testing.assert_allclose(as_cm.samples, 10 * _expected_samples(capture, "mm"), rtol=1e-12)


def _patch(path: Path, old: bytes, new: bytes) -> None:
    data = path.read_bytes()
    assert data.count(old) == 1
    path.write_bytes(data.replace(old, new))


def test_missing_units_warn_and_assume_mm(tmp_path: Path, rng: np.random.Generator) -> None:
    capture = make_capture(rng)
    path = tmp_path / "trial.c3d"
    write_c3d(path, capture, units="m")
    _patch(path, b"UNITS", b"UNITX")  # the parameter disappears
    with pytest.warns(UnitsWarning, match="assuming millimetres"):
        back = read_c3d(path)
    assert back.units == "mm"
    np.testing.assert_allclose(back.samples, _expected_samples(capture, "m") * 1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_c3d(path, units="m").units == "m"


def test_labels_beyond_255_points(tmp_path: Path, rng: np.random.Generator) -> None:
    labels = tuple(f"S{k // 4}:{'HLRN'[k % 4]}" for k in range(600))
    capture = make_capture(rng, n_points=600, n_frames=12, labels=labels)
    path = tmp_path / "many.c3d"
    write_c3d(path, capture)
    layout = read_c3d_layout(path)
    assert len(layout.get("POINT:LABELS").strings()) == 255
    assert len(layout.get("POINT:LABELS2").strings()) == 255
    assert len(layout.get("POINT:LABELS3").strings()) == 90
    back = read_c3d(path)
    assert back.labels == labels
    _assert_same_fragments(capture, back)


def _write_points(path: Path, values: np.ndarray) -> None:
    """Overwrite the point block of a float C3D with raw ``(frames, points, 4)`` words."""
    layout = read_c3d_layout(path)
    data = bytearray(path.read_bytes())
    block = values.astype("<f4").tobytes()
    data[layout.data_offset : layout.data_offset + len(block)] = block
    path.write_bytes(bytes(data))


def test_invalid_sample_rules(tmp_path: Path, rng: np.random.Generator) -> None:
    capture = make_capture(rng, n_points=6, n_frames=4, hole_share=0)
    path = tmp_path / "rules.c3d"
    write_c3d(path, capture)
    words = np.ones((4, 6, 4), dtype=np.float32)
    words[..., 3] = 0
    words[1, 0, 3] = -1  # negative residual (Vicon's invalid)
    words[1, 1, 3] = -0.5  # any negative residual
    words[1, 2, 0] = np.nan
    words[1, 3, 1] = np.inf
    words[1, 4, :3] = 0  # exactly (0, 0, 0)
    words[1, 5, :2] = 0  # (0, 0, 1) is valid
    _write_points(path, words)
    # An infinity is corrupted data (NaN is a usual "missing"): read as missing, said once.
    with pytest.warns(NonFiniteSamplesWarning, match="1 sample"):
        dense = read_c3d(path).dense()
    missing = np.isnan(dense[..., 0])
    expected = np.zeros((4, 6), dtype=bool)
    expected[1, :5] = True
    np.testing.assert_array_equal(missing, expected)
    np.testing.assert_array_equal(dense[1, 5], [0.0, 0.0, 1e-3])


def test_integer_storage_and_scale(tmp_path: Path, rng: np.random.Generator) -> None:
    """A hand-made 16-bit integer file: coordinates are words times POINT:SCALE."""
    capture = make_capture(rng, n_points=2, n_frames=3, hole_share=0)
    path = tmp_path / "int.c3d"
    write_c3d(path, capture)
    layout = read_c3d_layout(path)
    data = bytearray(path.read_bytes())
    # Switch to integer storage with scale 0.5: header scale and POINT:SCALE.
    data[12:16] = struct.pack("<f", 0.5)
    scale_at = bytes(data).index(b"SCALE") + 5 + 2 + 2  # name, offset, type and dims
    data[scale_at : scale_at + 4] = struct.pack("<f", 0.5)
    words = np.array([[[10, -20, 30, 0], [0, 0, 0, 0]]] * 3, dtype="<i2")
    words[2, 0, 3] = -1
    block = words.tobytes()
    data[layout.data_offset : layout.data_offset + len(block)] = block
    path.write_bytes(bytes(data))
    dense = read_c3d(path).dense()
    np.testing.assert_allclose(dense[0, 0], [5e-3, -10e-3, 15e-3])
    assert np.isnan(dense[:, 1]).all()  # (0, 0, 0)
    assert np.isnan(dense[2, 0]).all()  # negative residual word


def test_dec_float_decoding_matches_c3d_package() -> None:
    c3d = pytest.importorskip("c3d")
    words = np.array([0x40800000, 0x3F800000, 0xC1200000, 0x41A00000, 0x4E6E6B28], np.uint32)
    # DEC words are stored with the 16-bit halves swapped relative to IEEE.
    raw = ((words >> 16) | (words << 16)).astype("<u4").tobytes()
    expected = [c3d.c3d.DEC_to_IEEE(int(w)) for w in np.frombuffer(raw, "<u4")]
    np.testing.assert_allclose(decode_dec_float(raw), expected, rtol=1e-7)
    assert decode_dec_float(struct.pack("<HH", 0x4080, 0))[0] == 1.0


def test_read_back_with_ezc3d_and_c3d(tmp_path: Path, rng: np.random.Generator) -> None:
    ezc3d = pytest.importorskip("ezc3d")
    c3d = pytest.importorskip("c3d")
    labels = tuple(f"*{k}" for k in range(300))
    capture = make_capture(rng, n_points=300, n_frames=20, labels=labels, first_frame=5)
    path = tmp_path / "trial.c3d"
    write_c3d(path, capture, units="mm")
    expected = capture.dense() * 1e3
    valid = np.isfinite(expected[..., 0])
    e = ezc3d.c3d(str(path))
    points = np.moveaxis(e["data"]["points"][:3], [0, 1, 2], [2, 1, 0])
    assert points.shape == expected.shape
    np.testing.assert_allclose(points[valid], expected[valid], rtol=1e-6)
    assert (e["data"]["meta_points"]["residuals"][0].T[~valid] < 0).all()
    ez_labels = list(e["parameters"]["POINT"]["LABELS"]["value"])
    ez_labels += list(e["parameters"]["POINT"]["LABELS2"]["value"])
    assert tuple(ez_labels) == labels
    with path.open("rb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(handle)
        frames = np.stack([p.copy() for _, p, _ in reader.read_frames()])
        assert reader.first_frame == 5
    np.testing.assert_allclose(frames[..., :3][valid], expected[valid], rtol=1e-6)
    assert (frames[..., 3][~valid] == -1).all()


def test_missing_file_and_bad_files(tmp_path: Path, rng: np.random.Generator) -> None:
    with pytest.raises(InputNotFoundError, match="not found"):
        read_capture(tmp_path / "absent.c3d")
    empty = tmp_path / "empty.c3d"
    empty.write_bytes(b"")
    with pytest.raises(InvalidFileError, match="512 bytes"):
        read_capture(empty)
    noise = tmp_path / "noise.c3d"
    noise.write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(InvalidFileError):
        read_capture(noise)
    with pytest.raises(InvalidFileError, match="folder"):
        read_capture(tmp_path)
    good = tmp_path / "good.c3d"
    write_c3d(good, make_capture(rng, n_points=20, n_frames=200))
    data = good.read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(data[: len(data) // 2 + 7])
    with pytest.raises(InvalidFileError, match="truncated"):
        read_capture(cut)
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    with pytest.raises(InvalidFileError, match="Trajectories"):
        read_capture(text)


def test_inspect_keys(tmp_path: Path, rng: np.random.Generator) -> None:
    labels = ("A:H", "A:L", "*3", "U7", "")
    capture = make_capture(rng, labels=labels)
    path = tmp_path / "trial.c3d"
    write_c3d(path, capture)
    facts = inspect_capture(path)
    assert list(facts) == [
        "n_points",
        "n_frames",
        "frame_rate",
        "units",
        "first_frame",
        "n_labeled",
        "n_unlabeled",
        "n_fragments",
        "valid_share",
        "software",
    ]
    assert facts["n_labeled"] == 2
    assert facts["n_unlabeled"] == 3
    assert facts["n_fragments"] == capture.n_fragments
    assert facts["valid_share"] == pytest.approx(capture.n_samples / (5 * 50))


@pytest.mark.parametrize("n_frames", [0, 1])
def test_zero_and_one_frame(tmp_path: Path, n_frames: int) -> None:
    positions = np.full((n_frames, 2, 3), np.nan)
    if n_frames:
        positions[0, 1] = [0.1, 0.2, 0.3]
    capture = Capture.from_dense(positions, ["*0", "*1"], 100.0)
    path = tmp_path / "tiny.c3d"
    write_c3d(path, capture)
    back = read_c3d(path)
    assert (back.n_frames, back.n_points, back.n_fragments) == (n_frames, 2, n_frames)


def test_long_capture_uses_long_frames(tmp_path: Path) -> None:
    n_frames = 70_000
    positions = np.full((n_frames, 1, 3), np.nan)
    positions[[0, 69_999], 0] = [1.0, 2.0, 3.0]
    capture = Capture.from_dense(positions, ["*0"], 100.0)
    path = tmp_path / "long.c3d"
    write_c3d(path, capture)
    back = read_c3d(path)
    assert back.n_frames == n_frames
    np.testing.assert_array_equal(back.fragment_start, [0, 69_999])


def test_truncation_rules(tmp_path: Path, rng: np.random.Generator) -> None:
    """A file cut at a block boundary is refused; one that stops after a whole frame reads."""
    capture = make_capture(rng, n_points=32, n_frames=40, hole_share=0)  # 512-byte frames
    path = tmp_path / "full.c3d"
    write_c3d(path, capture)
    data = path.read_bytes()
    offset = read_c3d_layout(path).data_offset
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(data[: offset + 20 * 512])
    with pytest.raises(InvalidFileError, match="truncated"):
        read_c3d(cut)
    # 20 whole frames and 16 bytes more of a frame: still truncated.
    cut.write_bytes(data[: offset + 20 * 512 + 16])
    with pytest.raises(InvalidFileError, match="truncated"):
        read_c3d(cut)
    # A writer that stops after whole frames without padding (ezc3d and c3d read it).
    small = make_capture(rng, n_points=3, n_frames=40, hole_share=0)  # 48-byte frames
    write_c3d(path, small)
    stopped = tmp_path / "stopped.c3d"
    stopped.write_bytes(path.read_bytes()[: read_c3d_layout(path).data_offset + 25 * 48])
    with pytest.warns(TruncatedDataWarning, match="declares 40 frames but holds 25"):
        back = read_c3d(stopped)
    assert back.n_frames == 25
    np.testing.assert_allclose(back.dense(), small.dense()[:25], rtol=1e-6)
