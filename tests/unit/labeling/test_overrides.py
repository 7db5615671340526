"""User overrides: the TOML schema, its validation, and how the labeler applies it."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.data import STATUS_GHOST, STATUS_LABELED
from crowdmocap.errors import ConfigError, InputNotFoundError
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling import label_capture, load_overrides
from crowdmocap.labeling.overrides import FragmentRef, Overrides, overrides_from_dict

from ._scenes import make_scene, single_file

LANE = CircleLane(2.0)

EXAMPLE = """
[[link]]
a = { point = 1, first_frame = 0 }
b = { point = 2, first_frame = 10 }

[[forbid]]
a = { point = 3, first_frame = 0 }
b = { point = 4, first_frame = 5 }

[[assign]]
point = 5
first_frame = 7
participant = "P02"
marker = "N"

[[drop]]
point = 6
first_frame = 100
"""


def test_load_example(tmp_path):
    path = tmp_path / "overrides.toml"
    path.write_text(EXAMPLE)
    overrides = load_overrides(path)
    assert overrides.link == ((FragmentRef(1, 0), FragmentRef(2, 10)),)
    assert overrides.forbid == ((FragmentRef(3, 0), FragmentRef(4, 5)),)
    assert overrides.assign[0].participant == "P02"
    assert overrides.assign[0].marker == "N"
    assert overrides.drop == (FragmentRef(6, 100),)
    assert not overrides.empty
    assert Overrides().empty


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"merge": []}, "Unknown table"),
        ({"drop": [{"point": 1}]}, "Missing key"),
        ({"drop": [{"point": 1, "first_frame": 0, "why": "x"}]}, "Unknown key"),
        ({"drop": [{"point": -1, "first_frame": 0}]}, "non-negative integer"),
        ({"drop": [{"point": "a", "first_frame": 0}]}, "non-negative integer"),
        ({"drop": {"point": 1, "first_frame": 0}}, "array of tables"),
        ({"assign": [{"point": 1, "first_frame": 0, "participant": 3}]}, "participant"),
        (
            {"assign": [{"point": 1, "first_frame": 0, "participant": "P01", "marker": "X"}]},
            "marker",
        ),
        (
            {"link": [{"a": {"point": 1, "first_frame": 0}, "b": {"point": 1, "first_frame": 0}}]},
            "two different",
        ),
    ],
)
def test_invalid_overrides(table, message):
    with pytest.raises(ConfigError, match=message):
        overrides_from_dict(table, markers=("H", "L", "R", "N"))


def test_missing_and_broken_files(tmp_path):
    with pytest.raises(InputNotFoundError, match="not found"):
        load_overrides(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[drop]\npoint = 1")
    with pytest.raises(ConfigError, match="TOML"):
        load_overrides(bad)


def _scene(rng):
    s, d = single_file(4, 5.0, rng=rng)
    return make_scene(s, d, rng=rng, loss=0.1)


def test_unknown_fragment_is_a_clear_error(rng):
    scene = _scene(rng)
    with pytest.raises(ConfigError, match="no fragment at frame"):
        FragmentRef(0, 100000).resolve(scene.capture)
    with pytest.raises(ConfigError, match="holds no fragment"):
        FragmentRef(10000, 0).resolve(scene.capture)


def test_drop_and_assign_are_applied(rng):
    """A dropped fragment becomes a ghost; an assigned one goes where the user said."""
    scene = _scene(rng)
    cap = scene.capture
    base = label_capture(cap, LANE, n_participants=4)
    f_drop, f_move = 0, int(np.argmax(cap.fragment_length))
    ref_drop = FragmentRef(int(cap.fragment_point[f_drop]), int(cap.fragment_start[f_drop]))
    ref_move = FragmentRef(int(cap.fragment_point[f_move]), int(cap.fragment_start[f_move]))
    target = (base.participant[f_move] + 1) % 4
    from crowdmocap.labeling.overrides import Assignment

    overrides = Overrides(
        drop=(ref_drop,), assign=(Assignment(ref_move, base.participants[target], "H"),)
    )
    result = label_capture(cap, LANE, n_participants=4, overrides=overrides)
    assert result.status[f_drop] == STATUS_GHOST
    assert result.status[f_move] == STATUS_LABELED
    assert result.participant[f_move] == target
    assert result.markers[result.marker[f_move]] == "H"
    result.marker_set()  # the H it displaced is no longer held twice


def test_assign_to_unknown_participant(rng):
    scene = _scene(rng)
    cap = scene.capture
    from crowdmocap.labeling.overrides import Assignment

    ref = FragmentRef(int(cap.fragment_point[0]), int(cap.fragment_start[0]))
    with pytest.raises(ConfigError, match="participant"):
        label_capture(
            cap, LANE, n_participants=4, overrides=Overrides(assign=(Assignment(ref, "P99"),))
        )


def test_forbid_separates_two_fragments(rng):
    """Two fragments of one walker, forbidden together, end with different outcomes."""
    scene = _scene(rng)
    cap = scene.capture
    base = label_capture(cap, LANE, n_participants=4)
    same = np.flatnonzero(base.participant == base.participant[0])
    a, b = int(same[0]), int(same[1])
    ref = [FragmentRef(int(cap.fragment_point[f]), int(cap.fragment_start[f])) for f in (a, b)]
    result = label_capture(
        cap, LANE, n_participants=4, overrides=Overrides(forbid=((ref[0], ref[1]),))
    )
    pa, pb = result.participant[a], result.participant[b]
    assert pa < 0 or pb < 0 or pa != pb


def test_forced_link_moves_the_second_fragment(rng):
    """``[[link]]``: the second fragment joins the participant of the first."""
    scene = _scene(rng)
    cap = scene.capture
    base = label_capture(cap, LANE, n_participants=4)
    a = int(np.argmax(cap.fragment_length))
    others = np.flatnonzero((base.participant >= 0) & (base.participant != base.participant[a]))
    b = int(others[np.argmin(cap.fragment_length[others])])
    ref = [FragmentRef(int(cap.fragment_point[f]), int(cap.fragment_start[f])) for f in (a, b)]
    result = label_capture(
        cap, LANE, n_participants=4, overrides=Overrides(link=((ref[0], ref[1]),))
    )
    assert result.status[b] == STATUS_LABELED
    assert result.participant[b] == result.participant[a]
    result.marker_set()
