"""[waves]: old flat keys migrate to the method tables; a wrong key names its table."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from companion.config import Config, ConfigError, UnknownKeyError, dump_toml, loads_config
from companion.config.sections.waves import FLAT_KEYS, migrate_waves, wave_methods
from companion.core.waves.methods.ar import ArConfig
from companion.core.waves.methods.ar_kf import ArKfConfig
from companion.core.waves.methods.lsq_kf import LsqKfConfig
from companion.core.waves.methods.paper_fft_kf import PaperFftKfConfig
from companion.io.flight_log import read_flight_log
from companion.replay.run import _as_flown

OLD_RUN = next((Path(__file__).parents[2] / "io" / "fixtures" / "log-9397723").glob("run-*"))


def test_migration_moves_every_flat_key_and_leaves_the_input_alone() -> None:
    old = {"method": "ar", "kalman_p0": 5.0, "lsq_process_noise": 2e-5, "ar_kf_order": 16, "window_s": 60.0}
    moved = migrate_waves(old)
    assert moved.section == {
        "method": "ar",
        "window_s": 60.0,
        "paper-fft-kf": {"p0": 5.0},
        "lsq-kf": {"p0": 5.0, "process_noise": 2e-5},
        "ar-kf": {"order": 16},
    }
    assert "waves.kalman_p0 -> waves.lsq-kf.p0" in moved.moved
    assert moved.clashes == ()
    assert old["kalman_p0"] == 5.0, "the input mapping is not modified"


def test_a_key_in_both_places_is_an_error_naming_both() -> None:
    text = "[waves]\nar_order = 12\n[waves.ar]\norder = 24\n"
    with pytest.raises(ConfigError, match=r"waves\.ar_order is the old name of waves\.ar\.order"):
        loads_config(text, source="old.toml")


def test_an_old_flat_file_loads_to_the_same_values_as_its_tables() -> None:
    flat = loads_config(
        '[waves]\nkalman_r = 0.07\nkalman_p0 = 3.0\nlsq_fallback = "ar"\nar_dt_s = 0.2\nar_kf_dt_s = 0.5\n'
    )
    tables = loads_config(
        '[waves.paper-fft-kf]\nr = 0.07\np0 = 3.0\n[waves.lsq-kf]\nfallback = "ar"\np0 = 3.0\n'
        "[waves.ar]\ndt_s = 0.2\n[waves.ar-kf]\ndt_s = 0.5\n"
    )
    assert flat == tables
    assert flat.waves.methods.get(PaperFftKfConfig).r == 0.07
    assert flat.waves.methods.get(LsqKfConfig).fallback == "ar"
    assert flat.waves.methods.get(ArConfig).dt_s == 0.2
    assert flat.waves.methods.get(ArKfConfig).dt_s == 0.5


def test_the_old_flight_logs_recorded_config_loads_with_its_values() -> None:
    info = read_flight_log(OLD_RUN).run_info
    assert info is not None
    old = tomllib.loads(info.config_toml)["waves"]
    assert "lsq_process_noise" in old, "the fixture has the flat layout"
    cfg = loads_config(info.config_toml, source="old log")
    lsq = cfg.waves.methods.get(LsqKfConfig)
    assert lsq.process_noise == old["lsq_process_noise"]
    assert "lsq_fallback" not in old, "recorded before lsq-kf's fallback existed"
    flown = _as_flown(cfg, info.config_toml).waves.methods
    assert flown.get(LsqKfConfig).fallback == "ar", "replayed as it flew: on the AR of the observations"
    assert not flown.get(ArKfConfig).forward_backward, "and ar-kf fitted forward only"
    today = loads_config(dump_toml(Config()))
    assert _as_flown(today, dump_toml(Config())) == today, "a log recorded today flies as recorded"
    assert cfg.waves.methods.get(PaperFftKfConfig).r == old["kalman_r"]
    assert set(FLAT_KEYS) - {"lsq_fallback", "ar_kf_order", "ar_kf_dt_s"} <= set(old)


def test_a_wrong_key_in_a_table_names_the_table_and_its_keys() -> None:
    with pytest.raises(UnknownKeyError) as info:
        loads_config("[waves.lsq-kf]\nprocess_nosie = 1e-5\n", source="my.toml")
    msg = str(info.value)
    assert "my.toml: unknown key waves.lsq-kf.process_nosie = 1e-05" in msg
    assert "process_noise" in msg


def test_an_unknown_table_lists_the_method_tables() -> None:
    with pytest.raises(UnknownKeyError, match=r"\[waves\.ar-kf\]"):
        loads_config("[waves.kalman9000]\nq = 1\n")
    with pytest.raises(ConfigError, match=r"\[waves\.ar\] must be a table"):
        loads_config("[waves]\nar = 3\n")


def test_method_choices_and_tables_come_from_the_registry() -> None:
    assert "lsq-kf" in wave_methods()
    assert set(Config().waves.methods.names()) <= set(wave_methods())
    with pytest.raises(ConfigError, match=r"waves\.method = 'kalman9000' must be one of 'lsq-kf'"):
        loads_config('[waves]\nmethod = "kalman9000"\n')


def test_dump_writes_the_tables_and_reads_back_equal() -> None:
    cfg = loads_config("[waves.ar-kf]\norder = 20\n")
    text = dump_toml(cfg)
    assert "[waves.ar-kf]\norder = 20\n" in text
    assert loads_config(text) == cfg
