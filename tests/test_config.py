from pathlib import Path

import pytest

from gripsight.config import (
    Config,
    SlipParams,
    apply_overrides,
    config_to_toml,
    load_config,
)
from gripsight.errors import ConfigError


def test_defaults_are_s0_values() -> None:
    slip = load_config().slip
    assert slip.background.max_depth_m == 0.30
    assert slip.majority == 0.5
    assert slip.horizontal_band_deg == 25.0
    assert slip.direction_pixels == 10_000
    assert slip.layers == (1, 2, 4, 8)
    f = slip.flow
    assert (f.pyr_scale, f.levels, f.winsize_px, f.iterations, f.poly_n, f.poly_sigma) == (
        0.5, 3, 15, 3, 5, 1.2
    )
    assert (slip.filter.order, slip.filter.cutoff_hz, slip.filter.sample_rate_hz) == (
        1, 20.0, 1000.0
    )
    s = slip.stabilise.filter
    assert (s.order, s.cutoff_hz, s.sample_rate_hz) == (2, 10.0, 1000.0)


def test_file_and_overrides(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("[slip]\nthreshold_px = 2.5\nlayers = [1, 4]\n[slip.flow]\nlevels = 5\n")
    cfg = load_config(path, ["slip.threshold_px=1.5", "slip.background.no_reading_as_near=false"])
    assert cfg.slip.threshold_px == 1.5  # --set wins over the file
    assert cfg.slip.layers == (1, 4)
    assert cfg.slip.flow.levels == 5
    assert cfg.slip.background.no_reading_as_near is False
    assert cfg.slip.majority == 0.5  # untouched keys keep defaults


def test_show_output_reads_back_unchanged(tmp_path: Path) -> None:
    cfg = load_config(
        None, ["slip.threshold_px=0.75", "slip.fingers.left_closure_to_x_px=[[0,1],[1,2]]"]
    )
    path = tmp_path / "shown.toml"
    path.write_text(config_to_toml(cfg))
    assert load_config(path) == cfg
    assert load_config(path) != Config()


def test_integers_are_accepted_for_floats() -> None:
    assert load_config(None, ["slip.threshold_px=2"]).slip.threshold_px == 2.0


@pytest.mark.parametrize(
    "override, message",
    [
        ("slip.threshold_px=abc", "slip.threshold_px: expected a number, got 'abc'"),
        ("slip.nope=1", "unknown key slip.nope"),
        ("slip.flow.levels=1.5", "slip.flow.levels: expected an integer"),
        ("slip.flow.method=magic", "slip.flow.method: expected one of"),
        ("slip.majority=0", r"slip.majority: expected in \(0, 1\]"),
        ("slip.layers=[]", "slip.layers: expected a non-empty list"),
        ("slip.filter.cutoff_hz=600", "cutoff_hz"),
        ("threshold", "expected key=value"),
        ("slip.threshold_px.x=1", "is a value, not a section"),
    ],
)
def test_bad_overrides_name_the_key(override: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_config(None, [override])


def test_bad_files_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "missing.toml"
    with pytest.raises(ConfigError, match="missing.toml: no such configuration file"):
        load_config(missing)
    broken = tmp_path / "broken.toml"
    broken.write_text("[slip\n")
    with pytest.raises(ConfigError, match="broken.toml: not valid TOML"):
        load_config(broken)
    typo = tmp_path / "typo.toml"
    typo.write_text("[slip]\nthreshhold_px = 1\n")
    with pytest.raises(ConfigError, match="typo.toml: unknown key slip.threshhold_px"):
        load_config(typo)


def test_params_are_frozen() -> None:
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        SlipParams().threshold_px = 3.0  # type: ignore[misc]
    assert apply_overrides(Config(), []) == Config()


def test_paper_preset_turns_every_addition_off(tmp_path: Path) -> None:
    from gripsight.config import preset_config

    paper = preset_config("paper").slip
    assert paper.flow.method == "farneback"
    assert paper.flow.crop_to_mask is False and paper.flow.scale == 1.0
    assert paper.early_stop is False and paper.horizontal_test == "mean"
    assert paper.background.missing_depth == "invalid"
    # A file on the preset changes only what it names.
    path = tmp_path / "c.toml"
    path.write_text("[slip]\nthreshold_px = 2.5\n")
    loaded = load_config(path, ["slip.layers=[1, 2]"], preset="paper").slip
    assert loaded.threshold_px == 2.5 and loaded.layers == (1, 2)
    assert loaded.flow == paper.flow
    with pytest.raises(ConfigError, match="preset"):
        preset_config("fast")  # type: ignore[arg-type]
