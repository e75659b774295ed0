"""The camera calibration a process flies with: ``[camera]``, or the camera_info file it names.

:func:`camera_model_from_config` is what the app, the lockstep episodes and the benchmarks call to
build their camera model, so a calibration file set in ``camera.camera_info_yaml`` is used
everywhere or the process does not start: a missing, unreadable or unsupported file is a
:class:`~companion.config.errors.ConfigError` naming the key, the file and the problem. Relative
paths are relative to the working directory, like ``logs.directory``.
"""

from __future__ import annotations

from pathlib import Path

from companion.config.errors import ConfigFileError
from companion.config.sections.camera import CameraConfig
from companion.core.vision.camera_model import (
    Intrinsics,
    format_camera_info,
    intrinsics_from_config,
    parse_camera_info,
)
from companion.core.vision.errors import CalibrationError

__all__ = ["camera_model_from_config", "read_camera_info", "write_camera_info"]

_KEY = "camera.camera_info_yaml"


def read_camera_info(path: str | Path) -> Intrinsics:
    """The intrinsics in a camera_info YAML file; :class:`ConfigFileError` names the file."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ConfigFileError(f"{_KEY} = {str(p)!r}: cannot read: {err.strerror or err}") from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigFileError(f"{_KEY} = {str(p)!r}: not UTF-8 text (byte {err.start})") from err
    try:
        return parse_camera_info(text)
    except CalibrationError as err:
        raise ConfigFileError(f"{_KEY} = {str(p)!r}: {err}") from err


def camera_model_from_config(cam: CameraConfig) -> Intrinsics:
    """The camera model to fly with: the file ``cam.camera_info_yaml`` when set, else ``[camera]``."""
    if not cam.camera_info_yaml:
        return intrinsics_from_config(cam)
    return read_camera_info(cam.camera_info_yaml)


def write_camera_info(path: str | Path, intr: Intrinsics, *, camera_name: str = "zerotilt_down") -> None:
    """Write ``intr`` as a ROS camera_info YAML file (``camera.camera_info_yaml`` reads it)."""
    Path(path).write_text(format_camera_info(intr, camera_name=camera_name), encoding="utf-8")
