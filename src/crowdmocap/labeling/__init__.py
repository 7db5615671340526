"""Automatic labeling of raw crowd captures (paper section 3.2).

Stages: :mod:`~crowdmocap.labeling.ghosts`, :mod:`~crowdmocap.labeling.grouping`,
:mod:`~crowdmocap.labeling.linking` (with :mod:`~crowdmocap.labeling.tracks` and
:mod:`~crowdmocap.labeling.assignment`), :mod:`~crowdmocap.labeling.naming`;
:func:`label_capture` composes them and applies the user's
:mod:`~crowdmocap.labeling.overrides`.
"""

from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.overrides import (
    Assignment,
    FragmentRef,
    Overrides,
    load_overrides,
    overrides_from_dict,
)
from crowdmocap.labeling.pipeline import label_capture, participant_ids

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
