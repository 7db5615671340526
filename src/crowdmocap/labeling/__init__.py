"""Automatic labeling of raw crowd captures (paper section 3.2).

Stages: :mod:`~crowdmocap.labeling.ghosts`, :mod:`~crowdmocap.labeling.grouping`,
:mod:`~crowdmocap.labeling.linking` (with :mod:`~crowdmocap.labeling.tracks` and
:mod:`~crowdmocap.labeling.assignment`), :mod:`~crowdmocap.labeling.naming`;
:func:`label_capture` composes them and applies the user's
:mod:`~crowdmocap.labeling.overrides`.

The public names are imported on first use (PEP 562), so that importing
:mod:`crowdmocap.labeling.options` (done by every command) stays cheap and does not
import scipy or the pipeline.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from crowdmocap.labeling.options import LabelingOptions
    from crowdmocap.labeling.overrides import (
        Assignment,
        FragmentRef,
        Overrides,
        load_overrides,
        overrides_from_dict,
    )
    from crowdmocap.labeling.pipeline import label_capture, participant_ids

#: Public name -> module that defines it.
_SOURCES: dict[str, str] = {
    "Assignment": "crowdmocap.labeling.overrides",
    "FragmentRef": "crowdmocap.labeling.overrides",
    "LabelingOptions": "crowdmocap.labeling.options",
    "Overrides": "crowdmocap.labeling.overrides",
    "label_capture": "crowdmocap.labeling.pipeline",
    "load_overrides": "crowdmocap.labeling.overrides",
    "overrides_from_dict": "crowdmocap.labeling.overrides",
    "participant_ids": "crowdmocap.labeling.pipeline",
}

__all__ = [
    "Assignment",
    "FragmentRef",
    "LabelingOptions",
    "Overrides",
    "label_capture",
    "load_overrides",
    "overrides_from_dict",
    "participant_ids",
]


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use."""
    module = _SOURCES.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """Module attributes, the lazily imported public names included."""
    return sorted(set(globals()) | set(__all__))
