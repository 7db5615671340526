from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from crowdmocap.io import write_json


def test_numpy_values_and_non_finite_numbers_become_strict_json(tmp_path: Path) -> None:
    path = tmp_path / "a.json"
    write_json(
        path,
        {"a": np.float64(1.5), "b": np.arange(3), "c": [np.nan, np.inf], "d": Path("x/y")},
    )
    text = path.read_text(encoding="utf-8")
    assert text.endswith("\n")
    assert "NaN" not in text
    assert "Infinity" not in text
    assert json.loads(text) == {"a": 1.5, "b": [0, 1, 2], "c": [None, None], "d": "x/y"}
