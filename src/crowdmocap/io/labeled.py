"""Labeled captures: reading ``Subject:Marker`` labels, and writing ``labeled.c3d``."""

from __future__ import annotations

import os

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import (
    DEFAULT_MARKERS,
    STATUS_LABELED,
    STATUS_UNASSIGNED,
    Capture,
    Labeling,
)
from crowdmocap.errors import InvalidDataError
from crowdmocap.io.c3d_writer import write_c3d
from crowdmocap.io.capture import is_unlabeled_name

__all__ = ["labeling_from_labels", "write_labeled_c3d"]


def _check_no_overlap(
    key: NDArray[np.int64],
    start: NDArray[np.int64],
    stop: NDArray[np.int64],
    names: NDArray[np.int64],
    labels: tuple[str, ...],
    what: str,
    path: str | None = None,
) -> None:
    """Raise when two fragments with the same key share a frame.

    ``names`` gives, per fragment, the index of the label to name in the message.
    """
    order = np.lexsort((start, key))
    key, start, stop, names = key[order], start[order], stop[order], names[order]
    for group in np.unique(key):
        rows = np.flatnonzero(key == group)
        reach = np.maximum.accumulate(stop[rows])
        clash = np.flatnonzero(start[rows[1:]] < reach[:-1])
        if clash.size:
            later = rows[clash[0] + 1]
            earlier = rows[: clash[0] + 1][np.argmax(stop[rows[: clash[0] + 1]] > start[later])]
            first, second = int(names[earlier]), int(names[later])
            if first != second and labels[first] == labels[second]:
                which = f"Points {first} and {second}, both labeled {labels[first]!r},"
            else:
                which = f"Points {labels[first]!r} and {labels[second]!r} both"
            raise InvalidDataError(
                f"{which} hold {what} at frame {int(start[later])}.",
                path=path,
                hint="remove or relabel one of them in the capture software so that points "
                "with the same subject and marker never overlap in time",
            )


def labeling_from_labels(
    capture: Capture, *, markers: tuple[str, ...] = DEFAULT_MARKERS
) -> Labeling | None:
    """Return the labeling written in a capture's labels, or None for a raw capture.

    A capture is labeled when every label that is not an unlabeled name (``*12``,
    ``U7``, empty) reads ``<subject>:<marker>`` with the marker in ``markers``, and at
    least one does. Participants are the subjects in order of first appearance; points
    with unlabeled names are ``unassigned``. Several points with the same subject and
    marker are merged (they become fragments of the same participant marker).

    Raises
    ------
    InvalidDataError
        When two points of the same subject and marker overlap in time (the message
        names both labels and the frame).
    """
    participants: list[str] = []
    point_participant = np.full(capture.n_points, -1, dtype=np.int64)
    point_marker = np.full(capture.n_points, -1, dtype=np.int64)
    for index, label in enumerate(capture.labels):
        if is_unlabeled_name(label):
            continue
        subject, sep, name = label.strip().rpartition(":")
        subject, name = subject.strip(), name.strip()
        if not sep or not subject or name not in markers:
            return None
        if subject not in participants:
            participants.append(subject)
        point_participant[index] = participants.index(subject)
        point_marker[index] = markers.index(name)
    if not participants:
        return None
    participant = point_participant[capture.fragment_point]
    marker = point_marker[capture.fragment_point]
    labeled = participant >= 0
    status = np.where(labeled, STATUS_LABELED, STATUS_UNASSIGNED).astype(np.int8)
    if labeled.any():
        rows = np.flatnonzero(labeled)
        _check_no_overlap(
            participant[rows] * len(markers) + marker[rows],
            capture.fragment_start[rows],
            capture.fragment_stop[rows],
            capture.fragment_point[rows],
            capture.labels,
            "the same subject and marker",
            capture.source or None,
        )
    return Labeling(
        capture=capture,
        participants=tuple(participants),
        markers=tuple(markers),
        participant=participant,
        marker=marker,
        status=status,
    )


def write_labeled_c3d(
    path: str | os.PathLike[str], labeling: Labeling, input_capture: Capture
) -> None:
    """Write ``labeled.c3d``: the measured samples of the labeled fragments only.

    One point per participant marker, named ``<participant>:<marker>`` (participants
    in order, then markers), in the input's coordinates (not aligned), units, frame
    rate and first frame. Nothing is filled in.

    Parameters
    ----------
    path
        File to write.
    labeling
        The labeling; its capture's sample rows are those of ``input_capture``
        (splitting fragments never reorders samples).
    input_capture
        The capture as read, whose samples are written.

    Raises
    ------
    InvalidDataError
        When the two captures do not hold the same samples, or two labeled fragments
        hold the same participant marker at the same frame.
    """
    capture = labeling.capture
    if capture.n_samples != input_capture.n_samples or capture.n_frames != input_capture.n_frames:
        raise InvalidDataError(
            f"Expected the labeling's capture to hold the input's {input_capture.n_samples} "
            f"samples on {input_capture.n_frames} frames, but it holds {capture.n_samples} on "
            f"{capture.n_frames}.",
            hint="pass the capture that was labeled",
        )
    n_markers = len(labeling.markers)
    names = tuple(f"{p}:{m}" for p in labeling.participants for m in labeling.markers)
    keep = np.flatnonzero(labeling.status == STATUS_LABELED)
    point = labeling.participant[keep] * n_markers + labeling.marker[keep]
    start = capture.fragment_start[keep]
    length = capture.fragment_length[keep]
    _check_no_overlap(point, start, start + length, point, names, "one participant marker")
    order = np.lexsort((start, point))
    keep, point, start, length = keep[order], point[order], start[order], length[order]
    offset = np.concatenate(([0], np.cumsum(length))).astype(np.int64)
    rows = np.repeat(capture.fragment_offset[keep] - offset[:-1], length) + np.arange(offset[-1])
    out = Capture(
        frame_rate=input_capture.frame_rate,
        n_frames=input_capture.n_frames,
        labels=names,
        fragment_point=point,
        fragment_start=start,
        fragment_offset=offset,
        samples=input_capture.samples[rows] if rows.size else np.zeros((0, 3)),
        first_frame=input_capture.first_frame,
        units=input_capture.units,
        software="crowdmocap",
        source=str(path),
    )
    write_c3d(path, out, units=input_capture.units)
