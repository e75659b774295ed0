"""The one config schema: shipped files round-trip, every error class names file, key, value, range."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from benchmarks.bench_land_numeric import PLANT_TAU_S
from companion.config import (
    Config,
    ConfigError,
    ConfigFileError,
    ConfigRangeError,
    ConfigTypeError,
    UnknownKeyError,
    dump_toml,
    load_config,
    loads_config,
)
from companion.config.cli import TOML_HEADER
from companion.config.schema import section_fields

CONFIGS = Path(__file__).resolve().parents[3] / "configs"
SHIPPED = sorted(CONFIGS.glob("*.toml"))


def test_the_three_shipped_configs_exist() -> None:
    assert {p.name for p in SHIPPED} >= {"default.toml", "sitl.toml", "nuc.toml"}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_file_round_trips(path: Path) -> None:
    cfg = load_config(path)
    again = loads_config(dump_toml(cfg), source="dumped")
    assert again == cfg


def test_default_toml_is_exactly_the_schema_defaults() -> None:
    # regenerate with: zerotilt config show --toml > configs/default.toml
    text = (CONFIGS / "default.toml").read_text()
    assert text == TOML_HEADER + dump_toml(Config())


def test_nuc_config_overrides_only_what_it_names() -> None:
    cfg = load_config(CONFIGS / "nuc.toml")
    assert cfg.link.url.startswith("serial:/dev/serial/by-id/")  # a stable name, not ttyACM0/ttyUSB0
    assert cfg.logging.json_lines is True
    assert cfg.waves == Config().waves


def test_exact_prediction_config_retunes_only_the_controller() -> None:
    cfg = load_config(CONFIGS / "exact-prediction.toml")
    default = Config()
    assert dataclasses.replace(cfg, control=default.control) == default
    assert cfg.control.alpha_contact > 0.0
    assert default.control.alpha_contact == 0.0
    assert cfg.control.z_autopilot_lag_s == PLANT_TAU_S  # the numeric benchmark's plant lag
    assert cfg.control.alpha_l < default.control.alpha_l


def test_every_parameter_declares_unit_and_description() -> None:
    for section in dataclasses.fields(Config):
        section_cls = type(getattr(Config(), section.name))
        for f, _tp, spec in section_fields(section_cls):
            assert spec.unit, f"[{section.name}] {f.name} has no unit"
            assert spec.description, f"[{section.name}] {f.name} has no description"


def test_config_is_frozen() -> None:
    cfg = Config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.waves.fft_interval_s = 1.0  # type: ignore[misc]


def test_missing_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(ConfigFileError, match=r"nope\.toml: cannot read config file"):
        load_config(path)


def test_invalid_toml_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("[waves\nfft_interval_s = 5\n")
    with pytest.raises(ConfigFileError, match=r"broken\.toml: not valid TOML"):
        load_config(path)


def test_unknown_key_names_key_value_and_known_keys() -> None:
    with pytest.raises(UnknownKeyError) as info:
        loads_config("[waves]\nfft_intervall_s = 5.0\n", source="my.toml")
    msg = str(info.value)
    assert "my.toml" in msg
    assert "waves.fft_intervall_s = 5.0" in msg
    assert "fft_interval_s" in msg


def test_unknown_section_is_an_error() -> None:
    with pytest.raises(UnknownKeyError, match=r"my\.toml: unknown section \[wavez\]"):
        loads_config("[wavez]\nx = 1\n", source="my.toml")


def test_out_of_range_names_value_range_and_unit() -> None:
    with pytest.raises(ConfigRangeError) as info:
        loads_config("[waves]\nfft_interval_s = 0.1\n", source="my.toml")
    assert str(info.value) == "my.toml: waves.fft_interval_s = 0.1 is out of range; allowed [0.5, 120] s"


def test_non_finite_number_is_out_of_range() -> None:
    with pytest.raises(ConfigRangeError, match="fft_interval_s = nan"):
        loads_config("[waves]\nfft_interval_s = nan\n", source="my.toml")


def test_wrong_type_names_expected_type() -> None:
    with pytest.raises(ConfigTypeError) as info:
        loads_config('[link]\nsystem_id = "one"\n', source="my.toml")
    assert str(info.value) == "my.toml: link.system_id = 'one' must be an integer, allowed [1, 255]"


def test_bool_is_not_a_number_and_float_is_not_an_int() -> None:
    with pytest.raises(ConfigTypeError):
        loads_config("[waves]\nfft_interval_s = true\n")
    with pytest.raises(ConfigTypeError):
        loads_config("[link]\nsystem_id = 1.5\n")


def test_integer_is_accepted_for_a_float() -> None:
    cfg = loads_config("[waves]\nfft_interval_s = 5\n")
    assert cfg.waves.fft_interval_s == 5.0
    assert isinstance(cfg.waves.fft_interval_s, float)


def test_choice_outside_list_is_a_range_error() -> None:
    with pytest.raises(ConfigRangeError, match=r"logging\.level = 'LOUD' must be one of 'DEBUG'"):
        loads_config('[logging]\nlevel = "LOUD"\n')


def test_section_that_is_not_a_table() -> None:
    with pytest.raises(ConfigTypeError, match=r"\[waves\] must be a table"):
        loads_config("waves = 3\n")


def test_all_problems_are_reported_together() -> None:
    text = '[waves]\nfft_interval_s = -1\nbogus = 2\n[link]\nsystem_id = "x"\n'
    with pytest.raises(ConfigError) as info:
        loads_config(text, source="bad.toml")
    kinds = sorted(type(p).__name__ for p in info.value.problems)
    assert kinds == ["ConfigRangeError", "ConfigTypeError", "UnknownKeyError"]
    assert "3 problems" in str(info.value)
