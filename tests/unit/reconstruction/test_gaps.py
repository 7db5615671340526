"""Gap indexing: boundaries of the interior gaps and the frames inside them."""

import numpy as np

from crowdmocap.reconstruction.gaps import find_gaps, gap_frames


def test_find_gaps_and_gap_frames_on_a_hand_built_mask():
    has = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 0], dtype=bool)
    a, b = find_gaps(has)
    assert a.tolist() == [2, 5]  # leading and trailing frames are no interior gaps
    assert b.tolist() == [5, 7]
    frames, which = gap_frames(a, b)
    assert frames.tolist() == [3, 4, 6]
    assert which.tolist() == [0, 0, 1]
    assert np.array_equal(frames, np.flatnonzero(~has)[1:-1])


def test_find_gaps_without_gaps_is_empty():
    for has in (np.zeros(5, bool), np.ones(5, bool), np.eye(1, 5, 2, dtype=bool)[0]):
        a, b = find_gaps(has)
        assert a.size == b.size == 0
        frames, which = gap_frames(a, b)
        assert frames.size == which.size == 0
