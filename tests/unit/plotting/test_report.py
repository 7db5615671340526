"""The HTML report and its figures, on a hand-built reconstruction of ring walkers."""

from __future__ import annotations

import hashlib
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

import crowdmocap.plotting.report as report_module
from conftest import BODY, build_reconstruction
from crowdmocap.analysis.body_frame import (
    loss_statistics,
    walking_frame_skeletons,
)
from crowdmocap.errors import InvalidDataError
from crowdmocap.plotting.expected_error import (
    MAX_TRUSTED_ERROR_M,
    expected_errors,
)
from crowdmocap.plotting.report import FIGURES, write_report

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class _Page(HTMLParser):
    """Collect image sources and the participant table's body rows."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.rows: list[list[str]] = []
        self._table: str | None = None
        self._row: list[str] | None = None
        self._cell: list[str] | None = None
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = dict(attrs)
        if tag == "img":
            self.images.append(values["src"] or "")
        if tag == "table":
            self._table = values.get("id")
        if tag == "tr" and self._table == "participants":
            self._row = []
        if tag == "td" and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        if tag == "td" and self._row is not None and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        if tag == "tr" and self._row is not None:
            if self._row:
                self.rows.append(self._row)
            self._row = None
        if tag == "table":
            self._table = None

    def handle_data(self, data: str) -> None:
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def test_report_lists_every_figure_as_distinct_valid_pngs(report_dir):
    tmp_path, written = report_dir
    expected = ["report.html", *(f"figures/{name}" for name, _ in FIGURES)]
    assert written == expected
    page = _parse(tmp_path / "report.html")
    assert page.images == expected[1:]
    digests = set()
    for name in expected[1:]:
        data = (tmp_path / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE)
        image = imread(tmp_path / name)
        assert image.shape[0] > 200
        assert image.shape[1] > 500
        assert float(image[..., :3].std()) > 0.02  # not a blank canvas
        digests.add(hashlib.sha256(data).hexdigest())
    assert len(digests) == len(FIGURES)


def test_table_has_one_row_per_participant_and_flags_the_poor_one(
    report_dir, shared_reconstruction
):
    tmp_path, _ = report_dir
    page = _parse(tmp_path / "report.html")
    assert [row[0] for row in page.rows] == ["P01", "P02", "P03"]
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert html.count("<tr class='trusted'>") + html.count("<tr class='poor'>") == 3
    # The third walker loses 85 % of its samples in 2.5 s losses: beyond the paper's limit.
    assert page.rows[0][-1] == "ok"
    assert page.rows[2][-1].startswith("too poor to trust")
    marker_set = shared_reconstruction.labeling.marker_set()
    share, tau = loss_statistics(marker_set.visible, marker_set.frame_rate)
    _, worst, _ = expected_errors(share, tau)
    assert worst[2] > worst[0]
    # The share with markers in the table is the summary's.
    seen = marker_set.visible.any(axis=2).mean(axis=0)
    assert page.rows[0][1] == f"{100 * seen[0]:.1f} %"


def test_warnings_and_texts_are_shown_escaped(report_dir):
    tmp_path, _ = report_dir
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    warnings_at = html.index("id='warnings'")
    assert warnings_at < html.index("id='participants'") < html.index("<img")
    assert "The floor is tilted by &lt;3°&gt; &amp; was levelled." in html
    assert "linked &lt;b&gt;across&lt;/b&gt; a 1.2 s gap" in html
    assert "ring &lt;test&gt;.c3d" in html
    assert "<b>" not in html
    assert "P03" in html[warnings_at : html.index("id='participants'")]


def _only_cheap_figure(monkeypatch: pytest.MonkeyPatch) -> None:
    """Draw only the sources map: for tests about the page's text (keeps them fast)."""
    monkeypatch.setattr(report_module, "FIGURES", FIGURES[4:5])


def test_clean_trial_says_no_warning(rng, tmp_path, monkeypatch):
    _only_cheap_figure(monkeypatch)
    result = build_reconstruction(rng, loss=(0.0,), tau_s=(0.1,), warnings=(), speed=1.0)
    write_report(result, tmp_path)
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "No warning" in html
    assert "counter-clockwise" in html


def test_a_failing_figure_is_reported_not_fatal(small_reconstruction, tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("no sources to draw")

    monkeypatch.setattr(report_module, "FIGURES", FIGURES[3:5])
    monkeypatch.setattr(report_module, "plot_sources", broken)
    written = write_report(small_reconstruction, tmp_path)
    assert written == ["report.html", "figures/trajectories.png"]
    assert not (tmp_path / "figures" / "sources.png").exists()
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "The figure sources.png could not be drawn: no sources to draw" in html


@pytest.mark.parametrize("speed", [1.0, -1.0])
def test_skeletons_recover_the_body_layout(rng, speed):
    result = build_reconstruction(rng, speed=speed, loss=(0.2,), tau_s=(0.3,), n_ghosts=0)
    marker_set = result.labeling.marker_set()
    offsets, used = walking_frame_skeletons(marker_set, result.lane, direction=int(np.sign(speed)))
    assert (used > 50).all()
    np.testing.assert_allclose(offsets, np.broadcast_to(BODY, offsets.shape), atol=0.004)


def test_skeleton_of_a_participant_never_complete_is_nan(rng):
    result = build_reconstruction(rng, loss=(0.0,), tau_s=(0.1,), n_ghosts=0)
    marker_set = result.labeling.marker_set()
    positions = np.array(marker_set.positions)
    positions[:, 1, 0] = np.nan  # P02 never shows its head marker
    offsets, used = walking_frame_skeletons(
        marker_set.with_positions(positions), result.lane, direction=-1
    )
    assert used[1] == 0
    assert np.isnan(offsets[1]).all()
    assert np.isfinite(offsets[[0, 2]]).all()
    with pytest.raises(InvalidDataError, match="direction"):
        walking_frame_skeletons(marker_set, result.lane, direction=0)


def test_loss_statistics_on_a_hand_built_pattern():
    visible = np.ones((10, 2, 2), dtype=bool)
    visible[[2, 3, 6], 0, 1] = False  # two losses, 3 samples
    visible[:, 1, 0] = False  # one loss of 10 samples
    share, tau = loss_statistics(visible, frame_rate=10.0)
    np.testing.assert_allclose(share, [3 / 20, 10 / 20])
    np.testing.assert_allclose(tau, [1.5 / 10, 10 / 10])
    with pytest.raises(InvalidDataError, match="visible"):
        loss_statistics(np.ones((3, 2), dtype=bool), 10.0)


def test_expected_errors_read_the_shipped_measured_table():
    a = np.array([0.05, 0.9, np.nan])
    tau = np.array([0.1, 2.0, 1.0])
    mean, worst, source = expected_errors(a, tau)
    assert "measured" in source
    assert mean[0] < mean[1]
    assert worst[0] < worst[1]
    assert np.isnan(mean[2])
    _, paper_worst, _ = expected_errors(a, tau, method="paper")
    # The paper's own finding (section 4.1): max error beyond 0.3 m for a > 0.7, tau >= 2 s.
    assert paper_worst[1] > MAX_TRUSTED_ERROR_M


def test_report_html_has_no_external_reference(report_dir):
    tmp_path, _ = report_dir
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"(src|href)\s*=\s*['\"]?(https?:|//)", html)
    assert "<script" not in html


def test_a_participant_that_never_moves_is_warned_about(rng, tmp_path, monkeypatch):
    _only_cheap_figure(monkeypatch)
    result = build_reconstruction(rng, speed=0.0, loss=(0.0,), tau_s=(0.1,), warnings=())
    write_report(result, tmp_path)
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "P01, P02, P03 hardly move (median speed under 0.05 m/s)" in html


def test_summary_in_json_form_is_accepted(small_reconstruction, tmp_path, monkeypatch):
    from crowdmocap.pipeline import summarize

    _only_cheap_figure(monkeypatch)
    summary = summarize(small_reconstruction)
    name = small_reconstruction.trajectories.participants[0]
    summary["participants"][name]["longest_gap_s"] = None  # NaN written as null
    write_report(small_reconstruction, tmp_path, summary=summary)
    page = _parse(tmp_path / "report.html")
    assert page.rows[0][2] == "–"
