"""The chunked and incremental stages give, bit for bit, what one pass over all rows gives."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.labeling._tables import SampleTable, circular_difference, unwrap_segments
from crowdmocap.labeling.assignment import absorb_leftovers, build_participant_tracks
from crowdmocap.labeling.tracks import FlowField, build_flow_field, build_group_tracks

simulation = pytest.importorskip("crowdmocap.simulation")


@pytest.fixture(scope="module")
def scene():
    """A small simulated crowd in the lane frame, with its sample table."""
    opts = simulation.SceneOptions(n_participants=6, duration_s=8.0, reuse_points=True)
    trial = simulation.simulate_trial(opts, rng=np.random.default_rng(3))
    capture = trial.capture.with_samples(trial.alignment.apply(trial.capture.samples))
    return capture, SampleTable.build(capture, trial.lane)


def test_unwrap_segments_matches_a_loop_per_segment():
    """Each segment is unwrapped on its own, starting from its first value."""
    values = np.array([9.0, 9.5, 0.2, 0.4, 5.0, 9.9, 0.1, 3.0])
    starts = np.array([0, 4, 4, 7])  # a duplicate start: an empty segment
    out = unwrap_segments(values, starts, 10.0)
    expected = np.array([9.0, 9.5, 10.2, 10.4, 5.0, 9.9, 10.1, 3.0])
    np.testing.assert_allclose(out, expected, atol=1e-12)


def test_flow_field_does_not_depend_on_the_chunk_size(scene):
    """Sums added in row order give the same field whatever the chunk."""
    capture, table = scene
    rows = np.arange(0, table.frame.size, 2)
    one = build_flow_field(table, rows, capture.frame_rate, capture.n_frames, chunk_rows=1 << 30)
    small = build_flow_field(table, rows, capture.frame_rate, capture.n_frames, chunk_rows=97)
    assert np.array_equal(one.velocity, small.velocity)


def test_group_tracks_do_not_depend_on_the_chunk_size(scene, rng):
    """Group centres are the same, bit for bit, for any chunk of samples."""
    capture, table = scene
    group = np.where(
        rng.random(capture.n_fragments) < 0.2, -1, rng.integers(0, 9, capture.n_fragments)
    )
    a = build_group_tracks(capture, table, group, 9, chunk_samples=1 << 30)
    b = build_group_tracks(capture, table, group, 9, chunk_samples=101)
    for name in ("start", "stop", "offset", "s", "d", "count", "n_samples"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert int(a.n_samples.sum()) == int(np.count_nonzero(group[table.fragment] >= 0))


def test_advect_one_is_advect_for_one_point(rng):
    """The scalar path follows the same steps as the vectorised one."""
    flow = FlowField(rng.normal(1.0, 0.3, (40, 20)), 0.25, 0.5, 10.0)
    for _ in range(20):
        s0, t0, t1 = rng.uniform(0, 10), rng.uniform(0, 10), rng.uniform(-1, 11)
        one = flow.advect_one(s0, t0, t1)
        assert one == float(flow.advect(np.array([s0]), np.array([t0]), np.array([t1]))[0])
        assert flow.at_one(t0, s0) == float(flow.at(np.array([t0]), np.array([s0]))[0])


def test_absorb_leftovers_equals_rebuilding_after_every_merge(scene):
    """Lazy rebuilds give the merges an eager rebuild after each one gives."""
    capture, table = scene
    rate = capture.frame_rate
    # One group per fragment: every fragment of a participant beyond the first few is
    # left over, so several chains are absorbed.
    group = np.arange(capture.n_fragments)
    tracks = build_group_tracks(capture, table, group, capture.n_fragments)
    flow = build_flow_field(table, np.arange(table.frame.size), rate, capture.n_frames)
    order = np.argsort(-(tracks.stop - tracks.start), kind="stable")
    members = [order[k : k + 1] for k in range(6)]
    leftovers = [order[k : k + 1] for k in range(6, order.size)]
    got_members, got = absorb_leftovers(tracks, members, leftovers, flow, rate, capture.n_frames)
    # Eager reference.
    ref_members = list(members)
    ptracks = build_participant_tracks(tracks, ref_members, flow, rate, capture.n_frames)
    expected = []
    for k, groups in enumerate(leftovers):
        frames = np.concatenate([np.arange(tracks.start[g], tracks.stop[g]) for g in groups])
        s_c = np.mod(np.concatenate([tracks.s[tracks.block(g)] for g in groups]), tracks.period)
        sub = slice(None, None, max(1, frames.size // 200))
        frames, s_c = frames[sub], s_c[sub]
        overlap = ptracks.measured[frames].mean(axis=0)
        diff = np.abs(circular_difference(s_c[:, None], ptracks.s[frames], tracks.period))
        finite = np.isfinite(diff)
        count = finite.sum(axis=0)
        cost = np.where(finite, diff, 0.0).sum(axis=0) / np.maximum(count, 1)
        cost = np.where((count > 0) & (overlap <= 0.1), cost, np.inf)
        best = int(np.argsort(cost)[0])
        runner = float(np.sort(cost)[1])
        if not (cost[best] < 0.4 and cost[best] < 0.6 * runner):
            continue
        ref_members[best] = np.concatenate((ref_members[best], groups))
        ptracks = build_participant_tracks(tracks, ref_members, flow, rate, capture.n_frames)
        expected.append((k, best))
    assert [(k, p) for k, p, *_ in got] == expected
    assert len(expected) >= 1
    for a, b in zip(got_members, ref_members, strict=True):
        assert np.array_equal(a, b)
