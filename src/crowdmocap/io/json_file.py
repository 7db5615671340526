"""Strict, deterministic JSON files (``alignment.json``, ``summary.json``, ``scene.json``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["write_json"]


def _plain(value: Any) -> Any:
    """Numpy scalars and arrays as Python values, paths as text, non-finite floats as None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: str | Path, content: Any) -> None:
    """Write ``content`` as strict JSON (no NaN: non-finite numbers become null).

    Keys keep their order (it is meaningful); the text ends with a newline.
    """
    text = json.dumps(_plain(content), indent=2, allow_nan=False)
    Path(path).write_text(text + "\n", encoding="utf-8")
