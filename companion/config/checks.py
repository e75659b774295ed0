"""The checks a configuration must pass before a process flies with it, in one function.

:func:`load_config` checks each key against the schema. :func:`config_problems` adds every check
that needs several keys, another module's parser or the file system, by calling the code the
flight itself runs (the core's constructor, the pad layout, the link and frame URL parsers, the
signing-key parser, the calibration loader) so that ``zerotilt config check`` and ``zerotilt run``
cannot disagree: both call :func:`load_flight_config`. Each problem is one
:class:`~companion.config.errors.ConfigError` line naming the key.

Replay and campaigns load recorded or generated configs with :func:`load_config` alone: a log
replayed on another computer need not find the vehicle's calibration file or serial port.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from companion.config.errors import ConfigError, ConfigRangeError
from companion.config.loader import load_config, raise_problems
from companion.config.model import Config

__all__ = ["config_problems", "load_flight_config"]

Check = Callable[[Config, str, str], list[ConfigError]]


def _problem(source: str, text: str) -> ConfigError:
    return ConfigRangeError(f"{source}: {text}")


def _control(cfg: Config, source: str, method: str) -> list[ConfigError]:
    from companion.core.control.errors import ControlError
    from companion.core.pipeline import make_core
    from companion.core.waves.errors import WavesError

    c = cfg.control
    if c.control_steps > c.horizon_steps:
        return [
            _problem(
                source,
                f"control.control_steps = {c.control_steps} must not exceed "
                f"control.horizon_steps = {c.horizon_steps} (M_c <= M_p)",
            )
        ]
    try:
        make_core(cfg, method=method)
    except (ControlError, WavesError, ValueError, ArithmeticError) as err:
        return [_problem(source, f"[control]/[waves] with method {method!r} build no controller: {err}")]
    return []


def _pad_tags(cfg: Config, source: str, _method: str) -> list[ConfigError]:
    from companion.core.vision.errors import LayoutError
    from companion.core.vision.pose import layout_from_config

    if not cfg.vision.pad_tags:
        return [_problem(source, "vision.pad_tags is empty: the pad needs at least one tag")]
    try:
        layout_from_config(cfg.vision)
    except LayoutError as err:
        return [_problem(source, f"vision.{err}")]
    return []


def _link(cfg: Config, source: str, _method: str) -> list[ConfigError]:
    from companion.app import parse_frame_url
    from companion.io.errors import LinkError
    from companion.io.mavlink_link import link_config_problems

    out = [_problem(source, line) for line in link_config_problems(cfg.link)]
    try:
        parse_frame_url(cfg.link.frame_url)
    except LinkError as err:
        out.append(_problem(source, f"link.frame_url: {err}"))
    return out


def _logs_directory(cfg: Config, source: str, _method: str) -> list[ConfigError]:
    if not cfg.logs.enabled:
        return []
    directory = Path(cfg.logs.directory)
    where = f"logs.directory = {str(directory)!r}"
    if directory.exists() and not directory.is_dir():
        return [_problem(source, f"{where} is a file, not a directory")]
    probe = directory
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        return [_problem(source, f"{where} cannot be created: {str(probe)!r} is not a directory")]
    if not os.access(probe, os.W_OK | os.X_OK):
        return [_problem(source, f"{where} is not writable ({str(probe)!r} refuses new files)")]
    return []


def _calibration(cfg: Config, source: str, _method: str) -> list[ConfigError]:
    from companion.io.calibration import camera_model_from_config

    try:
        camera_model_from_config(cfg.camera)
    except ConfigError as err:
        return [_problem(source, str(err))]
    return []


_CHECKS: tuple[Check, ...] = (_control, _pad_tags, _link, _logs_directory, _calibration)


def config_problems(cfg: Config, *, source: str = "<config>", method: str = "mpc-ne") -> list[ConfigError]:
    """Every problem that keeps ``cfg`` from flying landing ``method``; empty when it can fly."""
    problems: list[ConfigError] = []
    for check in _CHECKS:
        problems.extend(check(cfg, source, method))
    return problems


def load_flight_config(path: Path | str | None, *, method: str = "mpc-ne") -> Config:
    """:func:`load_config` and :func:`config_problems`: the config `run` flies with, or a
    :class:`ConfigError` listing every problem (``problems`` holds one error per line)."""
    source = "<defaults>" if path is None else str(path)
    cfg = load_config(path)
    problems = config_problems(cfg, source=source, method=method)
    if problems:
        raise_problems(problems, source)
    return cfg
