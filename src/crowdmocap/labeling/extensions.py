"""Where a walker was last seen: its track extended by the short pieces that continue it.

Linking works on tracks long enough to be trusted (several markers at once, or one
marker for a second or more). A walker in a jam is often seen in between through one
marker for a fraction of a second: too little to be linked, but it says where the walker
still was. Scored from the end of the long track, a link to a neighbour's reappearance
seconds later may fit the crowd's flow; scored from the short pieces, it would need the
walker to run. :func:`track_extensions` follows each kept track through the short
pieces that clearly continue it; linking scores gaps from the end so extended.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdmocap.labeling._tables import FloatArray, IntArray, circular_difference
from crowdmocap.labeling.tracks import GroupTracks

__all__ = ["TrackExtensions", "track_extensions"]


@dataclass(frozen=True)
class TrackExtensions:
    """The last frame and place where each track's walker is seen.

    Parameters
    ----------
    last
        ``(n_groups,)`` last frame of the track or of the short pieces continuing it.
    s
        ``(n_groups,)`` centre along the lane on that frame.
    """

    last: IntArray
    s: FloatArray


def track_extensions(
    tracks: GroupTracks,
    keep: IntArray,
    spare: IntArray,
    frame_rate: float,
    *,
    max_gap_s: float = 1.0,
    distance_m: float = 0.1,
    growth_m_per_s: float = 0.2,
    max_lateral_m: float = 0.25,
    ambiguity_ratio: float = 2.0,
    moving_m_per_s: float = 0.2,
) -> TrackExtensions:
    """Extend the tracks ``keep`` through the short tracks ``spare`` that continue them.

    A spare track continues a kept one when it starts at most ``max_gap_s`` after that
    one (or the spare track last added to it) was last seen, within ``distance_m``
    (plus ``growth_m_per_s`` per second of gap) along the lane of where it was and
    ``max_lateral_m`` across, and every other track, ending before it or seen when it
    starts, lies ``ambiguity_ratio`` times farther. Behind a track that was walking at
    its end (``moving_m_per_s`` or faster along the lane) the distance does not grow:
    a walker does not step back, and a piece behind it is the follower's. Spare tracks
    are taken in order of start; each continues one track at most.

    Parameters
    ----------
    tracks
        Group centre tracks.
    keep
        Tracks linked by the matching.
    spare
        Short tracks that are no ghosts (moving with the crowd, not static).
    frame_rate
        Frames per second.
    max_gap_s, distance_m, growth_m_per_s, max_lateral_m, ambiguity_ratio, moving_m_per_s
        See above.

    Returns
    -------
    TrackExtensions
        For tracks not extended (and those not in ``keep``), their own last frame.
    """
    n = tracks.n_groups
    last = tracks.stop - 1
    s_last = tracks.s_at(np.arange(n), last) if n else np.zeros(0)
    d_last = tracks.d[tracks.offset[:-1] + last - tracks.start] if n else np.zeros(0)
    out_last = last.copy()
    out_s = s_last.copy()
    if keep.size == 0 or spare.size == 0:
        return TrackExtensions(out_last, out_s)
    period = tracks.period
    max_gap = round(max_gap_s * frame_rate)
    # Current end of every kept track (frame, s, d), updated as pieces join it.
    end_f = last[keep].astype(np.int64)
    end_s = s_last[keep].astype(np.float64)
    end_d = d_last[keep].astype(np.float64)
    # Walking direction at each kept track's end (0: standing, or too short to tell).
    velocity = np.nan_to_num(tracks.end_velocity(keep, frame_rate, at_end=True))
    direction = np.where(np.abs(velocity) >= moving_m_per_s, np.sign(velocity), 0.0)
    for c in spare[np.argsort(tracks.start[spare], kind="stable")].tolist():
        start = int(tracks.start[c])
        s_c = float(tracks.s[tracks.offset[c]])
        d_c = float(tracks.d[tracks.offset[c]])
        gap = start - end_f
        before = (gap >= 1) & (gap <= max_gap)
        ahead = circular_difference(np.full(keep.size, s_c), end_s, period)
        dist = np.abs(ahead)
        behind = direction * ahead < 0
        limit = distance_m + np.where(behind, 0.0, growth_m_per_s * gap / frame_rate)
        fits = before & (dist <= limit) & (np.abs(end_d - d_c) <= max_lateral_m)
        if not fits.any():
            continue
        best = int(np.argmin(np.where(fits, dist, np.inf)))
        # Rivals: other kept tracks ending shortly before, or seen where it starts.
        alive = (tracks.start[keep] <= start) & (tracks.stop[keep] > start)
        s_alive = tracks.s_at(keep, np.full(keep.size, start))
        rival = np.concatenate(
            (
                dist[before & (np.arange(keep.size) != best)],
                np.abs(circular_difference(np.full(keep.size, s_c), s_alive, period))[alive],
            )
        )
        if rival.size and rival.min() < ambiguity_ratio * max(dist[best], 0.02):
            continue
        stop = int(tracks.stop[c])
        end_f[best] = stop - 1
        end_s[best] = float(tracks.s_at(np.array([c]), np.array([stop - 1]))[0])
        end_d[best] = float(tracks.d[tracks.offset[c + 1] - 1])
    out_last[keep] = end_f
    out_s[keep] = end_s
    return TrackExtensions(out_last, out_s)
