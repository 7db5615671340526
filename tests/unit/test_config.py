from __future__ import annotations

from pathlib import Path

import pytest

from crowdmocap.config import Config, load_config
from crowdmocap.errors import ConfigError, InputNotFoundError


def test_defaults_are_the_papers_parameters() -> None:
    config = Config()
    assert config.estimation.t0_s == 0.1
    assert config.estimation.n_coefficients == (2, 2, 1)
    assert config.labeling.group_mean_distance_m == 0.13
    assert config.labeling.group_max_distance_m == 0.33
    assert config.markers == ("H", "L", "R", "N")


def test_paper_preset_uses_the_duration_ghost_rule() -> None:
    config = Config.paper()
    assert config.method == "paper"
    assert config.labeling.ghost_rule == "duration"
    assert config.labeling.ghost_min_duration_s == 1.0


def test_toml_is_read_into_typed_options(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(
        'markers = ["A", "B", "C", "D"]\n[lane]\nshape = "circle"\nradius = 2\n'
        "[estimation]\nn_coefficients = [2, 2, 2]\n"
    )
    config = load_config(path)
    assert config.markers == ("A", "B", "C", "D")
    assert config.lane.radius == 2.0
    assert isinstance(config.lane.radius, float)
    assert config.estimation.n_coefficients == (2, 2, 2)
    assert config.estimation.t0_s == 0.1  # untouched keys keep their default


def test_unknown_key_is_rejected_with_its_name(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("[estimation]\nt0 = 0.2\n")
    with pytest.raises(ConfigError, match=r"Unknown key\(s\) t0 in estimation"):
        load_config(path)


def test_wrong_type_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('[labeling]\nlink_max_gap_s = "long"\n')
    with pytest.raises(ConfigError, match=r"labeling\.link_max_gap_s to be a number"):
        load_config(path)


def test_bad_syntax_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("[lane\n")
    with pytest.raises(ConfigError, match="Not a valid TOML"):
        load_config(path)
    with pytest.raises(InputNotFoundError, match="not found"):
        load_config(tmp_path / "absent.toml")


def test_invalid_method_and_markers() -> None:
    with pytest.raises(ConfigError, match="method"):
        Config(method="best")
    with pytest.raises(ConfigError, match="four distinct marker names"):
        Config(markers=("H", "H", "R", "N"))
