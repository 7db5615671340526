"""Read C3D files with ezc3d or the c3d package, one JSON line per file (run in a subprocess).

Usage: ``python library_probe.py ezc3d|c3d FILE...``. A library that crashes the process
on a file loses only that file: the caller restarts after the last line printed.
"""

from __future__ import annotations

import json
import sys
import warnings


def probe_ezc3d(path: str) -> dict[str, object]:
    import ezc3d

    c = ezc3d.c3d(path)
    points = c["data"]["points"]
    return {
        "n_points": int(points.shape[1]),
        "n_frames": int(points.shape[2]),
        "frame_rate": float(c["header"]["points"]["frame_rate"]),
    }


def probe_c3d(path: str) -> dict[str, object]:
    import c3d

    with open(path, "rb") as handle:
        reader = c3d.Reader(handle)
        n_frames = sum(1 for _ in reader.read_frames(copy=False))
        return {
            "n_points": int(reader.point_used),
            "n_frames": n_frames,
            "frame_rate": float(reader.point_rate),
        }


def main() -> None:
    library, paths = sys.argv[1], sys.argv[2:]
    probe = probe_ezc3d if library == "ezc3d" else probe_c3d
    warnings.simplefilter("ignore")
    for path in paths:
        try:
            result: dict[str, object] = {"path": path, **probe(path)}
        except Exception as exc:  # noqa: BLE001 - any library failure is an answer here
            result = {"path": path, "error": f"{type(exc).__name__}: {exc}"[:200]}
        print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
