"""Core containers of crowdmocap.

All containers are frozen dataclasses of numpy arrays, time first, SI units inside
(metres, seconds, hertz) and NaN for missing values. They are built and validated in
exactly one place, their ``__post_init__``.

``Capture``
    A raw or labeled capture as read from a file: a list of input points, each
    holding zero or more *fragments* (maximal runs of valid samples), stored
    compactly as one contiguous block of samples per fragment.
``MarkerSet``
    Markers assigned to participants: a dense ``(n_frames, n_participants,
    n_markers, 3)`` array (a crowd has at most a few hundred markers).
``Trajectories``
    One position per participant per frame, with how it was obtained.
``Labeling``
    The per-fragment decision of the labeling stage.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Final

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import InvalidDataError

__all__ = [
    "DEFAULT_MARKERS",
    "SOURCES",
    "STATUSES",
    "Capture",
    "Labeling",
    "MarkerSet",
    "Trajectories",
    "find_runs",
]

#: Default marker names: head, left shoulder, right shoulder (outer), right shoulder (inner).
DEFAULT_MARKERS: Final[tuple[str, ...]] = ("H", "L", "R", "N")

#: How a trajectory sample was obtained (``Trajectories.source`` holds indices into this).
SOURCES: Final[tuple[str, ...]] = (
    "markers",
    "fit",
    "interpolated",
    "neighbours",
    "extrapolated",
    "absent",
)
SOURCE_MARKERS: Final = 0
SOURCE_FIT: Final = 1
SOURCE_INTERPOLATED: Final = 2
SOURCE_NEIGHBOURS: Final = 3
SOURCE_EXTRAPOLATED: Final = 4
SOURCE_ABSENT: Final = 5

#: Fragment statuses (``Labeling.status`` holds indices into this).
STATUSES: Final[tuple[str, ...]] = ("labeled", "ghost", "unassigned")
STATUS_LABELED: Final = 0
STATUS_GHOST: Final = 1
STATUS_UNASSIGNED: Final = 2

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.asarray(array)
    if array.flags.writeable:
        array = array.view()
        array.flags.writeable = False
    return array


def find_runs(valid: NDArray[np.bool_]) -> tuple[IntArray, IntArray]:
    """Find the maximal runs of ``True`` along the first axis of a 1-D mask.

    Parameters
    ----------
    valid
        Boolean mask of shape ``(n,)``.

    Returns
    -------
    starts, stops
        Start (inclusive) and stop (exclusive) index of each run, in order.
    """
    valid = np.asarray(valid, dtype=bool)
    if valid.ndim != 1:
        raise InvalidDataError(f"Expected a 1-D mask, but got shape {valid.shape}.")
    padded = np.concatenate(([False], valid, [False]))
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return edges[0::2].astype(np.int64), edges[1::2].astype(np.int64)


@dataclass(frozen=True)
class Capture:
    """A capture as a compact list of fragments.

    A *fragment* is a maximal run of valid samples of one input point. One point may
    hold many fragments (some software reuses points for later markers), and the
    fragments of one point never overlap in time.

    Parameters
    ----------
    frame_rate
        Frames per second (Hz); need not be an integer.
    n_frames
        Number of frames of the capture; frames are numbered ``0..n_frames-1``.
    labels
        One label per input point, in file order.
    fragment_point
        ``(n_fragments,)`` index into ``labels`` of each fragment's point.
    fragment_start
        ``(n_fragments,)`` first frame (0-based) of each fragment.
    fragment_offset
        ``(n_fragments + 1,)`` offsets of each fragment's block in ``samples``;
        fragment ``i`` has ``fragment_offset[i+1] - fragment_offset[i]`` samples on
        consecutive frames from ``fragment_start[i]``.
    samples
        ``(n_samples, 3)`` positions in metres.
    first_frame
        The file's own number for frame 0 (C3D header first frame), kept for export.
    units
        Unit of the source file (``"mm"``, ``"cm"`` or ``"m"``); ``samples`` are metres.
    software
        Software that wrote the file, when it says.
    source
        Path of the file read, or a description.
    """

    frame_rate: float
    n_frames: int
    labels: tuple[str, ...]
    fragment_point: IntArray
    fragment_start: IntArray
    fragment_offset: IntArray
    samples: FloatArray
    first_frame: int = 1
    units: str = "mm"
    software: str | None = None
    source: str = ""

    def __post_init__(self) -> None:
        rate = float(self.frame_rate)
        if not np.isfinite(rate) or rate <= 0:
            raise InvalidDataError(
                f"Expected a positive frame_rate, but got {self.frame_rate!r}.",
                hint="give the frame rate in hertz",
            )
        if int(self.n_frames) < 0:
            raise InvalidDataError(f"Expected n_frames >= 0, but got {self.n_frames}.")
        point = np.asarray(self.fragment_point, dtype=np.int64)
        start = np.asarray(self.fragment_start, dtype=np.int64)
        offset = np.asarray(self.fragment_offset, dtype=np.int64)
        samples = np.asarray(self.samples, dtype=np.float64)
        if samples.ndim != 2 or samples.shape[1] != 3:
            raise InvalidDataError(f"Expected samples of shape (n, 3), but got {samples.shape}.")
        if point.ndim != 1 or start.shape != point.shape or offset.shape != (point.size + 1,):
            raise InvalidDataError(
                "Expected fragment_point and fragment_start of shape (n_fragments,) and "
                f"fragment_offset of shape (n_fragments + 1,), but got {point.shape}, "
                f"{start.shape} and {offset.shape}."
            )
        if offset[0] != 0 or offset[-1] != samples.shape[0] or np.any(np.diff(offset) <= 0):
            raise InvalidDataError(
                "Expected fragment_offset to start at 0, grow strictly and end at n_samples."
            )
        n_points = len(self.labels)
        if point.size and (point.min() < 0 or point.max() >= n_points):
            raise InvalidDataError("Expected fragment_point to index labels.")
        if point.size and (start.min() < 0 or (start + np.diff(offset)).max() > self.n_frames):
            raise InvalidDataError("Expected every fragment to lie within 0..n_frames-1.")
        object.__setattr__(self, "frame_rate", rate)
        object.__setattr__(self, "n_frames", int(self.n_frames))
        object.__setattr__(self, "labels", tuple(str(label) for label in self.labels))
        object.__setattr__(self, "fragment_point", _frozen(point))
        object.__setattr__(self, "fragment_start", _frozen(start))
        object.__setattr__(self, "fragment_offset", _frozen(offset))
        object.__setattr__(self, "samples", _frozen(samples))

    # ------------------------------------------------------------------ sizes
    @property
    def n_points(self) -> int:
        """Number of input points."""
        return len(self.labels)

    @property
    def n_fragments(self) -> int:
        """Number of fragments."""
        return int(self.fragment_point.size)

    @property
    def n_samples(self) -> int:
        """Number of valid samples."""
        return int(self.samples.shape[0])

    @property
    def fragment_length(self) -> IntArray:
        """``(n_fragments,)`` number of samples (frames) of each fragment."""
        return np.diff(self.fragment_offset)

    @property
    def fragment_stop(self) -> IntArray:
        """``(n_fragments,)`` frame after the last frame of each fragment (exclusive)."""
        return self.fragment_start + self.fragment_length

    @property
    def duration_s(self) -> float:
        """Duration of the capture in seconds."""
        return self.n_frames / self.frame_rate

    # -------------------------------------------------------- sample indexing
    def sample_fragment(self) -> IntArray:
        """``(n_samples,)`` index of the fragment each sample belongs to."""
        return np.repeat(np.arange(self.n_fragments, dtype=np.int64), self.fragment_length)

    def sample_frame(self) -> IntArray:
        """``(n_samples,)`` frame (0-based) of each sample."""
        frag = self.sample_fragment()
        within = np.arange(self.n_samples, dtype=np.int64) - self.fragment_offset[frag]
        return self.fragment_start[frag] + within

    def fragment_samples(self, index: int) -> FloatArray:
        """Return the ``(length, 3)`` samples of fragment ``index``."""
        return self.samples[self.fragment_offset[index] : self.fragment_offset[index + 1]]

    # ------------------------------------------------------------ conversion
    def dense(self) -> FloatArray:
        """Return a dense ``(n_frames, n_points, 3)`` array, NaN where missing.

        Only for small captures (tests, plots): a raw capture with thousands of points
        is large in this form.
        """
        out = np.full((self.n_frames, self.n_points, 3), np.nan)
        frag = self.sample_fragment()
        out[self.sample_frame(), self.fragment_point[frag]] = self.samples
        return out

    @classmethod
    def from_dense(
        cls,
        positions: FloatArray,
        labels: tuple[str, ...] | list[str],
        frame_rate: float,
        **metadata: object,
    ) -> Capture:
        """Build a capture from a dense ``(n_frames, n_points, 3)`` array in metres.

        Samples with any non-finite coordinate are missing. Every maximal run of
        finite samples of a point becomes one fragment.
        """
        positions = np.asarray(positions, dtype=np.float64)
        if positions.ndim != 3 or positions.shape[2] != 3:
            raise InvalidDataError(
                f"Expected positions of shape (n_frames, n_points, 3), but got {positions.shape}."
            )
        n_frames, n_points, _ = positions.shape
        if len(labels) != n_points:
            raise InvalidDataError(f"Expected {n_points} labels, but got {len(labels)}.")
        valid = np.isfinite(positions).all(axis=2)  # (n_frames, n_points)
        # Runs along time for every point at once, point-major order.
        mask = valid.T  # (n_points, n_frames)
        padded = np.zeros((n_points, n_frames + 2), dtype=np.int8)
        padded[:, 1:-1] = mask
        change = np.diff(padded, axis=1)
        point_s, start = np.nonzero(change == 1)
        point_e, stop = np.nonzero(change == -1)
        order_s = np.lexsort((start, point_s))
        order_e = np.lexsort((stop, point_e))
        point_s, start = point_s[order_s], start[order_s]
        stop = stop[order_e]
        lengths = stop - start
        offset = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
        point_idx = np.repeat(point_s, lengths)
        frames = np.repeat(start - offset[:-1], lengths) + np.arange(offset[-1])
        samples = positions[frames, point_idx] if offset[-1] else np.zeros((0, 3))
        return cls(
            frame_rate=frame_rate,
            n_frames=n_frames,
            labels=tuple(labels),
            fragment_point=point_s.astype(np.int64),
            fragment_start=start.astype(np.int64),
            fragment_offset=offset,
            samples=samples,
            **metadata,  # type: ignore[arg-type]
        )

    def with_samples(self, samples: FloatArray) -> Capture:
        """Return a copy with new sample positions (same fragments), e.g. after alignment."""
        return replace(self, samples=np.asarray(samples, dtype=np.float64))

    def select_fragments(self, keep: NDArray[np.bool_] | IntArray) -> Capture:
        """Return a capture holding only the fragments selected by mask or indices."""
        index = np.asarray(keep)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        lengths = self.fragment_length[index]
        offset = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
        rows = np.repeat(self.fragment_offset[index] - offset[:-1], lengths) + np.arange(
            offset[-1]
        )
        return replace(
            self,
            fragment_point=self.fragment_point[index],
            fragment_start=self.fragment_start[index],
            fragment_offset=offset,
            samples=self.samples[rows],
        )

    def split_fragments(self, sample_cuts: IntArray) -> tuple[Capture, IntArray]:
        """Split fragments before the given sample rows.

        Parameters
        ----------
        sample_cuts
            Row indices into ``samples`` where a new fragment must start. Rows that
            already start a fragment are ignored.

        Returns
        -------
        capture
            The capture with the fragments split (same samples, same order).
        parent
            ``(new n_fragments,)`` index of the original fragment of each new one.
        """
        cuts = np.unique(np.asarray(sample_cuts, dtype=np.int64))
        if cuts.size and (cuts.min() < 0 or cuts.max() >= self.n_samples):
            raise InvalidDataError("Expected sample_cuts to index samples.")
        boundaries = np.union1d(self.fragment_offset[:-1], cuts)
        offset = np.concatenate((boundaries, [self.n_samples])).astype(np.int64)
        parent = np.searchsorted(self.fragment_offset, boundaries, side="right") - 1
        start = self.fragment_start[parent] + (boundaries - self.fragment_offset[parent])
        capture = replace(
            self,
            fragment_point=self.fragment_point[parent],
            fragment_start=start,
            fragment_offset=offset,
        )
        return capture, parent.astype(np.int64)


@dataclass(frozen=True)
class MarkerSet:
    """Markers assigned to participants.

    Parameters
    ----------
    frame_rate
        Frames per second (Hz).
    participants
        Participant ids, in output order.
    markers
        Marker names (default ``H, L, R, N``).
    positions
        ``(n_frames, n_participants, n_markers, 3)`` metres, NaN where not measured.
    """

    frame_rate: float
    participants: tuple[str, ...]
    markers: tuple[str, ...]
    positions: FloatArray

    def __post_init__(self) -> None:
        positions = np.asarray(self.positions, dtype=np.float64)
        expected = (len(self.participants), len(self.markers), 3)
        if positions.ndim != 4 or positions.shape[1:] != expected:
            raise InvalidDataError(
                "Expected positions of shape (n_frames, n_participants, n_markers, 3) = "
                f"(n, {expected[0]}, {expected[1]}, 3), but got {positions.shape}."
            )
        if not np.isfinite(self.frame_rate) or self.frame_rate <= 0:
            raise InvalidDataError(f"Expected a positive frame_rate, but got {self.frame_rate}.")
        positions = np.where(np.isfinite(positions).all(axis=-1, keepdims=True), positions, np.nan)
        object.__setattr__(self, "frame_rate", float(self.frame_rate))
        object.__setattr__(self, "participants", tuple(self.participants))
        object.__setattr__(self, "markers", tuple(self.markers))
        object.__setattr__(self, "positions", _frozen(positions))

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.positions.shape[0])

    @property
    def n_participants(self) -> int:
        """Number of participants."""
        return len(self.participants)

    @property
    def visible(self) -> NDArray[np.bool_]:
        """``(n_frames, n_participants, n_markers)`` True where a marker is measured."""
        return ~np.isnan(self.positions[..., 0])

    def with_positions(self, positions: FloatArray) -> MarkerSet:
        """Return a copy with new positions (same participants and markers)."""
        return replace(self, positions=positions)


@dataclass(frozen=True)
class Trajectories:
    """One position per participant per frame.

    Parameters
    ----------
    frame_rate
        Frames per second (Hz).
    participants
        Participant ids.
    positions
        ``(n_frames, n_participants, 3)`` metres in the lane frame, NaN where absent.
    source
        ``(n_frames, n_participants)`` index into :data:`SOURCES`.
    n_markers
        ``(n_frames, n_participants)`` number of measured markers.
    """

    frame_rate: float
    participants: tuple[str, ...]
    positions: FloatArray
    source: NDArray[np.int8]
    n_markers: NDArray[np.int8]

    def __post_init__(self) -> None:
        positions = np.asarray(self.positions, dtype=np.float64)
        source = np.asarray(self.source, dtype=np.int8)
        n_markers = np.asarray(self.n_markers, dtype=np.int8)
        shape = (positions.shape[0], len(self.participants))
        if positions.shape != (*shape, 3) or source.shape != shape or n_markers.shape != shape:
            raise InvalidDataError(
                "Expected positions (n_frames, n_participants, 3) and source, n_markers "
                f"(n_frames, n_participants), but got {positions.shape}, {source.shape}, "
                f"{n_markers.shape}."
            )
        if source.size and (source.min() < 0 or source.max() >= len(SOURCES)):
            raise InvalidDataError("Expected source codes indexing SOURCES.")
        object.__setattr__(self, "frame_rate", float(self.frame_rate))
        object.__setattr__(self, "participants", tuple(self.participants))
        object.__setattr__(self, "positions", _frozen(positions))
        object.__setattr__(self, "source", _frozen(source))
        object.__setattr__(self, "n_markers", _frozen(n_markers))

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.positions.shape[0])

    @property
    def n_participants(self) -> int:
        """Number of participants."""
        return len(self.participants)


@dataclass(frozen=True)
class Decision:
    """A labeling decision worth a user's review.

    Parameters
    ----------
    kind
        ``"link"``, ``"group"``, ``"unassigned"``, ``"ghost"``, ``"count"``...
    fragments
        Fragment indices concerned.
    cost
        Cost of the decision taken (lower is more certain).
    runner_up
        Cost of the best alternative, when there is one.
    participant
        Participant concerned, when there is one.
    detail
        Plain-words description.
    """

    kind: str
    fragments: tuple[int, ...]
    cost: float
    runner_up: float | None = None
    participant: str | None = None
    detail: str = ""

    def to_dict(self) -> dict[str, object]:
        """Return a JSON-ready dictionary."""
        return {
            "kind": self.kind,
            "fragments": list(self.fragments),
            "cost": None if not np.isfinite(self.cost) else float(self.cost),
            "runner_up": None
            if self.runner_up is None or not np.isfinite(self.runner_up)
            else float(self.runner_up),
            "participant": self.participant,
            "detail": self.detail,
        }


@dataclass(frozen=True)
class Labeling:
    """The decision of the labeling stage for every fragment.

    Parameters
    ----------
    capture
        The capture labeled; fragments may have been split where their samples jump
        from one marker to another, so it can hold more fragments than the input.
    participants
        Participant ids.
    markers
        Marker names.
    participant
        ``(n_fragments,)`` index into ``participants``, -1 when not labeled.
    marker
        ``(n_fragments,)`` index into ``markers``, -1 when not labeled.
    status
        ``(n_fragments,)`` index into :data:`STATUSES`.
    decisions
        Decisions worth a review, for ``summary.json``.
    info
        Free-form facts about the run (estimated participant count and how...).
    """

    capture: Capture
    participants: tuple[str, ...]
    markers: tuple[str, ...]
    participant: IntArray
    marker: IntArray
    status: NDArray[np.int8]
    decisions: tuple[Decision, ...] = ()
    info: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.capture.n_fragments
        participant = np.asarray(self.participant, dtype=np.int64)
        marker = np.asarray(self.marker, dtype=np.int64)
        status = np.asarray(self.status, dtype=np.int8)
        if participant.shape != (n,) or marker.shape != (n,) or status.shape != (n,):
            raise InvalidDataError(
                f"Expected participant, marker and status of shape ({n},), but got "
                f"{participant.shape}, {marker.shape}, {status.shape}."
            )
        labeled = status == STATUS_LABELED
        if np.any(participant[labeled] < 0) or np.any(marker[labeled] < 0):
            raise InvalidDataError("Expected every labeled fragment to have a participant/marker.")
        if participant.size and participant.max() >= len(self.participants):
            raise InvalidDataError("Expected participant indices below n_participants.")
        if marker.size and marker.max() >= len(self.markers):
            raise InvalidDataError("Expected marker indices below n_markers.")
        participant = np.where(labeled, participant, -1)
        marker = np.where(labeled, marker, -1)
        object.__setattr__(self, "participants", tuple(self.participants))
        object.__setattr__(self, "markers", tuple(self.markers))
        object.__setattr__(self, "participant", _frozen(participant))
        object.__setattr__(self, "marker", _frozen(marker))
        object.__setattr__(self, "status", _frozen(status))

    def _check_no_overlap(self) -> None:
        """Raise when two labeled fragments hold one marker of one participant at once."""
        cap = self.capture
        labeled = np.flatnonzero(self.status == STATUS_LABELED)
        if labeled.size < 2:
            return
        key = self.participant[labeled] * len(self.markers) + self.marker[labeled]
        start = cap.fragment_start[labeled]
        order = np.lexsort((start, key))
        key, start = key[order], start[order]
        stop = cap.fragment_stop[labeled][order]
        # Within one (participant, marker), fragments sorted by start must not overlap;
        # if any two overlap, two consecutive ones do.
        clash = np.flatnonzero((key[1:] == key[:-1]) & (start[1:] < stop[:-1]))
        if clash.size:
            i = clash[0]
            p, m = divmod(int(key[i + 1]), len(self.markers))
            frame = int(start[i + 1])
            raise InvalidDataError(
                f"Two fragments hold marker {self.markers[m]} of participant "
                f"{self.participants[p]} at frame {frame}.",
                hint="fix the labels or the overrides so that fragments do not overlap",
            )

    def marker_set(self) -> MarkerSet:
        """Scatter the labeled fragments into a dense :class:`MarkerSet`.

        Raises
        ------
        InvalidDataError
            When two labeled fragments hold the same marker of the same participant at
            the same frame.
        """
        shape, keep, flat = self._scatter()
        positions = np.full((*shape, 3), np.nan)
        positions.reshape(-1, 3)[flat] = self.capture.samples[keep]
        return MarkerSet(self.capture.frame_rate, self.participants, self.markers, positions)

    def visible(self) -> NDArray[np.bool_]:
        """``marker_set().visible`` without the positions (checked in the same way)."""
        shape, keep, flat = self._scatter()
        visible = np.zeros(shape, dtype=bool)
        visible.reshape(-1)[flat] = ~np.isnan(self.capture.samples[keep, 0])
        return visible

    def _scatter(self) -> tuple[tuple[int, int, int], NDArray[np.bool_], IntArray]:
        """Shape of a marker set, labeled samples, and their flat (frame, who, marker)."""
        cap = self.capture
        shape = (cap.n_frames, len(self.participants), len(self.markers))
        frag = cap.sample_fragment()
        keep = self.status[frag] == STATUS_LABELED
        frames = cap.sample_frame()[keep]
        who = self.participant[frag[keep]]
        which = self.marker[frag[keep]]
        flat = np.ravel_multi_index((frames, who, which), shape)
        self._check_no_overlap()
        return shape, keep, np.asarray(flat, dtype=np.int64)
