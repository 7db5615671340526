"""Self-calibration: choose how to bridge long gaps by hiding known spans.

Neither the lane interpolation nor the neighbours (eq. 6-8) is always better: it
depends on how much the walking speed changes and how strongly neighbours move
together, which differs between trials. So the trial itself decides. Spans of the
lengths to be bridged are hidden where a participant is well measured (data at
both ends, some marker on a fifth of the inside), every candidate
bridges them from the data outside, and its error against the measured positions
inside is recorded. The candidate with the smallest mean of the per-span maximum
error wins, per span length (and separately for the trial ends, where only one
side of data exists).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from crowdmocap.reconstruction._windows import WindowSums
from crowdmocap.reconstruction.gaps import gap_frames
from crowdmocap.reconstruction.lane_fill import _slope_left, _slope_right, fill_lane
from crowdmocap.reconstruction.neighbour_fill import fill_neighbours, fill_transfer, wave_delay

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = ["Calibration", "calibrate", "fill_ends_in_turn"]

#: Lengths (s) of the artificial spans; a real gap uses the nearest one.
SPAN_LENGTHS_S: tuple[float, ...] = (1.0, 2.0, 3.0, 5.0)
GAP_CANDIDATES: tuple[str, ...] = ("lane", "neighbours", "blend", "transfer")
#: Trial ends: no ``"transfer"``. It follows the walker ahead as it was ``delay``
#: frames before (behind: after), which at a real trial start (end) lies outside the
#: recording; on the artificial ends calibration makes inside the trial it is there,
#: so it scored better than it does (an 8-person oval replay starting from standstill:
#: max 537 -> 155 mm with the neighbours).
END_CANDIDATES: tuple[str, ...] = ("lane", "neighbours")
MIN_SPANS = 5
#: Spans per participant and length at most (evenly spread over the trial).
MAX_SPANS = 15
#: Participants measured at most (evenly chosen): the dynamics are the trial's.
MAX_PARTICIPANTS = 12


@dataclass(frozen=True)
class Calibration:
    """Measured errors (m) of each candidate per span length, and the choices.

    Parameters
    ----------
    lengths_s
        Span lengths tried.
    gap_error, end_error
        ``{candidate: [mean of per-span max error per length]}`` (NaN: not enough).
    gap_choice, end_choice
        Chosen candidate per length.
    n_spans
        Spans measured per length (gaps; ends use twice as many).
    delay_frames
        Wave delay (:func:`~crowdmocap.reconstruction.neighbour_fill.wave_delay`) used by
        the ``"transfer"`` candidate; pass it to ``fill_transfer(delay=...)``.
    """

    lengths_s: tuple[float, ...] = SPAN_LENGTHS_S
    gap_error: dict[str, list[float]] = field(default_factory=dict)
    end_error: dict[str, list[float]] = field(default_factory=dict)
    gap_choice: tuple[str, ...] = ("lane",) * len(SPAN_LENGTHS_S)
    end_choice: tuple[str, ...] = ("lane",) * len(SPAN_LENGTHS_S)
    n_spans: tuple[int, ...] = (0,) * len(SPAN_LENGTHS_S)
    delay_frames: int = 0

    def choose(self, duration_s: float, *, end: bool = False) -> str:
        """Candidate for a gap (or a trial end) of the given duration."""
        return (self.end_choice if end else self.gap_choice)[_nearest(duration_s)]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form for ``summary.json``."""

        def clean(values: list[float]) -> list[float | None]:
            return [None if not np.isfinite(v) else round(float(v), 5) for v in values]

        return {
            "span_lengths_s": list(self.lengths_s),
            "gap_error_m": {k: clean(v) for k, v in self.gap_error.items()},
            "end_error_m": {k: clean(v) for k, v in self.end_error.items()},
            "gap_choice": list(self.gap_choice),
            "end_choice": list(self.end_choice),
            "n_spans": list(self.n_spans),
            "wave_delay_frames": self.delay_frames,
        }


def _nearest(duration_s: float) -> int:
    """Index of the span length nearest (in ratio) to a duration."""
    ratio = np.asarray(SPAN_LENGTHS_S) / max(duration_s, 1e-3)
    return int(np.argmin(np.abs(np.log(ratio))))


def _span_max_error(
    frames: IntArray, which: IntArray, estimate: FloatArray, truth: FloatArray, good: BoolArray
) -> FloatArray:
    # Clipped at 1 m: one broken span must not decide the mean alone.
    err = np.where(good[frames], np.minimum(np.abs(estimate - truth[frames]), 1.0), np.nan)
    n_spans = int(which.max()) + 1 if which.size else 0
    out = np.full(n_spans, -np.inf)
    if which.size:
        # Each run of equal ``which`` (a span's frames, in order) reduced at once.
        starts = np.flatnonzero(np.concatenate(([True], which[1:] != which[:-1])))
        runs = np.maximum.reduceat(np.nan_to_num(err, nan=-np.inf), starts)
        np.maximum.at(out, which[starts], runs)
    return np.where(np.isfinite(out), out, np.nan)


def calibrate(
    s: FloatArray,
    d: FloatArray,
    z: FloatArray,
    has: BoolArray,
    good: BoolArray,
    s_all: FloatArray,
    *,
    frame_rate: float,
    length: float,
    velocity_width: int,
    level_width: int,
    end_width: int,
    relax: float,
    vmax: float,
    amax: float = np.inf,
    gap_lengths_s: tuple[float, ...] = SPAN_LENGTHS_S,
    end_lengths_s: tuple[float, ...] = SPAN_LENGTHS_S,
) -> Calibration:
    """Measure the candidates on artificial spans of every participant.

    Parameters
    ----------
    s, d, z
        ``(n, n_participants)`` lane coordinates at frames with data (NaN elsewhere;
        ``s`` unwrapped).
    has
        ``(n, n_participants)`` frames with data.
    good
        ``(n, n_participants)`` frames measured well enough to be a reference.
    s_all
        ``(n, n_participants)`` gap-free first pass of ``s``, for the neighbours.
    frame_rate, length
        Frame rate and lane length.
    velocity_width, level_width, end_width, relax, vmax, amax
        As for :func:`fill_lane` and :func:`extend_ends` (frames, metres per frame).
    gap_lengths_s, end_lengths_s
        Durations of the real gaps and trial ends to bridge: only the span lengths
        nearest to them are measured (a trial without long gaps costs nothing).

    Returns
    -------
    Calibration
    """
    n, n_part = s.shape
    gap_err: dict[str, list[list[FloatArray]]] = {
        c: [[] for _ in SPAN_LENGTHS_S] for c in GAP_CANDIDATES
    }
    end_err: dict[str, list[list[FloatArray]]] = {
        c: [[] for _ in SPAN_LENGTHS_S] for c in END_CANDIDATES
    }
    own_sums = {
        p: WindowSums(has[:, p].astype(float), np.where(has[:, p], s[:, p], 0.0))
        for p in range(n_part)
    }
    delay = wave_delay(s_all, length=length, max_lag=4 * velocity_width, smooth=velocity_width)
    gap_bins = {_nearest(g) for g in gap_lengths_s}
    end_bins = {_nearest(g) for g in end_lengths_s}

    def _ends(p: int, k: int, a: IntArray, b: IntArray, which: IntArray) -> None:
        """Trial ends: predict the span from one side only (after b, or before a)."""
        hp = has[:, p]
        s_sums, idx_p = own_sums[p], np.flatnonzero(hp)
        frames = gap_frames(a, b)[0]
        for sides, edge in (("after", b), ("before", a)):
            if sides == "after":
                slope = _slope_right(s_sums, edge, end_width, idx_p)
            else:
                slope = _slope_left(s_sums, edge, end_width, idx_p)
            v = np.clip(np.nan_to_num(slope), -vmax, vmax)
            s_hold = s[edge, p][which] + v[which] * (frames - edge[which])
            _, s_nh, _ = fill_neighbours(s_all, p, s[:, p], a, b, length=length, sides=sides)
            s_nh = np.where(np.isfinite(s_nh), s_nh, s_hold)
            end_err["lane"][k].append(_span_max_error(frames, which, s_hold, s[:, p], hp))
            end_err["neighbours"][k].append(_span_max_error(frames, which, s_nh, s[:, p], hp))

    chosen = np.unique(np.linspace(0, n_part - 1, min(n_part, MAX_PARTICIPANTS)).round())
    for p in chosen.astype(int).tolist():
        hp, gp = has[:, p], good[:, p]
        s_sums = own_sums[p]
        sums = (
            s_sums,
            WindowSums(hp.astype(float), np.where(hp, d[:, p], 0.0)),
            WindowSums(hp.astype(float), np.where(hp, z[:, p], 0.0)),
        )
        good_cum = np.concatenate(([0], np.cumsum(gp)))
        for k, seconds in enumerate(SPAN_LENGTHS_S):
            if k not in gap_bins and k not in end_bins:
                continue
            span = round(seconds * frame_rate)
            margin = max(velocity_width, end_width)
            a = np.arange(margin, n - margin - span - 1, max(span // 4, 1), dtype=np.int64)
            b = a + span + 1
            inside_good = good_cum[b] - good_cum[a + 1]
            keep = hp[a] & hp[b] & (inside_good >= span / 5)
            a, b = a[keep], b[keep]
            if a.size > MAX_SPANS:
                pick = np.linspace(0, a.size - 1, MAX_SPANS).round().astype(np.int64)
                a, b = a[pick], b[pick]
            if a.size == 0:
                continue
            _, which = gap_frames(a, b)
            if k in end_bins:
                _ends(p, k, a, b, which)
            if k not in gap_bins:
                continue
            frames, s_lane, _, _ = fill_lane(
                s[:, p],
                d[:, p],
                z[:, p],
                hp,
                a,
                b,
                velocity_width=velocity_width,
                level_width=level_width,
                relax=relax,
                vmax=vmax,
                amax=amax,
                sums=sums,
                across="linear",  # only s is measured here
            )
            _, which = gap_frames(a, b)
            _, s_nb, _ = fill_neighbours(s_all, p, s[:, p], a, b, length=length)
            s_nb = np.where(np.isfinite(s_nb), s_nb, s_lane)
            for name, est in (("lane", s_lane), ("neighbours", s_nb)):
                gap_err[name][k].append(_span_max_error(frames, which, est, s[:, p], gp))
            blend = 0.5 * (s_lane + s_nb)
            gap_err["blend"][k].append(_span_max_error(frames, which, blend, s[:, p], gp))
            _, s_tr, _ = fill_transfer(
                s_all, p, s[:, p], hp, a, b,
                length=length, velocity_width=velocity_width, vmax=vmax, amax=amax,
                own_sums=s_sums, delay=delay,
            )  # fmt: skip
            s_tr = np.where(np.isfinite(s_tr), s_tr, s_lane)
            gap_err["transfer"][k].append(_span_max_error(frames, which, s_tr, s[:, p], gp))

    def summarise(
        errors: dict[str, list[list[FloatArray]]], default: str
    ) -> tuple[dict[str, list[float]], tuple[str, ...], tuple[int, ...]]:
        table: dict[str, list[float]] = {}
        counts: list[int] = []
        for name, per_length in errors.items():
            row, sizes = [], []
            for chunks in per_length:
                values = np.concatenate(chunks) if chunks else np.zeros(0)
                values = values[np.isfinite(values)]
                row.append(float(values.mean()) if values.size >= MIN_SPANS else np.nan)
                sizes.append(int(values.size))
            table[name] = row
            if name == default:
                counts = sizes
        measured = [k for k in range(len(SPAN_LENGTHS_S)) if np.isfinite(table[default][k])]
        choice = []
        for k in range(len(SPAN_LENGTHS_S)):
            if not measured:
                choice.append(default)
                continue
            # A length without enough spans takes the choice of the nearest measured one.
            near = min(measured, key=lambda m: (abs(m - k), -m))
            scores = {name: table[name][near] for name in table if np.isfinite(table[name][near])}
            choice.append(min(scores, key=lambda c: scores[c]))
        return table, tuple(choice), tuple(counts)

    gap_table, gap_choice, counts = summarise(gap_err, "lane")
    end_table, end_choice, _ = summarise(end_err, "lane")
    return Calibration(SPAN_LENGTHS_S, gap_table, end_table, gap_choice, end_choice, counts, delay)


def fill_ends_in_turn(
    s: FloatArray,
    s_all: FloatArray,
    has: BoolArray,
    cal: Calibration,
    *,
    frame_rate: float,
    length: float,
    end_width: int,
    min_end_s: float,
) -> FloatArray:
    """Bridge every participant's trial ends as calibrated, shortest end first.

    Ends shorter than ``min_end_s`` and ends for which ``cal`` chooses the lane keep
    ``s_all`` (the lane speed held). The others are bridged from the neighbours (also
    for a participant seen for less than ``end_width`` frames), one end after the
    other from the shortest:
    every end bridged joins the frames known to the ones after it, and a neighbour
    known on too little of an end is passed over (``known`` of
    :func:`~crowdmocap.reconstruction.neighbour_fill.fill_neighbours`). So two lane
    neighbours missing together at the start do not each follow the other's rough
    first pass. One loop over the ends (at most two per participant).

    Parameters
    ----------
    s
        ``(n, n_participants)`` unwrapped ``s`` at frames with data.
    s_all
        ``(n, n_participants)`` gap-free ``s`` (interior gaps bridged already).
    has
        ``(n, n_participants)`` frames with data.
    cal
        The calibration (its end choices).
    frame_rate, length
        Frame rate and lane length.
    end_width
        A participant seen for fewer frames is bridged from the neighbours.
    min_end_s
        Shorter ends keep ``s_all``.

    Returns
    -------
    FloatArray
        A copy of ``s_all`` with the ends bridged.
    """
    n, n_part = s.shape
    out = np.array(s_all, dtype=np.float64, copy=True)
    known = np.array(has, dtype=bool, copy=True)
    ends: list[tuple[int, int, int, int, str]] = []
    for p in range(n_part):
        idx = np.flatnonzero(has[:, p])
        if idx.size == 0:
            continue
        brief = (idx[-1] - idx[0]) < end_width
        for lo, hi, sides in ((-1, int(idx[0]), "after"), (int(idx[-1]), n, "before")):
            frames = hi - lo - 1
            choice = "neighbours" if brief else cal.choose(frames / frame_rate, end=True)
            if frames / frame_rate < min_end_s or choice == "lane":
                known[lo + 1 : hi, p] = True
            else:
                ends.append((frames, p, lo, hi, sides))
    for _, p, lo, hi, sides in sorted(ends):
        a, b = np.array([lo]), np.array([hi])
        frames, s_fill, ok = fill_neighbours(
            out, p, s[:, p], a, b, length=length, sides=sides, known=known
        )
        out[frames[ok], p] = s_fill[ok]
        known[frames[ok], p] = True
    return out
