"""The root configuration: one frozen record per section, in one schema.

Adding a parameter: declare it with :func:`companion.config.schema.param` in its section module,
then regenerate ``configs/default.toml`` with ``zerotilt config show --toml > configs/default.toml``.
Adding a section: a new module under ``companion/config/sections`` and one field here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from companion.config.sections.camera import CameraConfig
from companion.config.sections.control import ControlConfig
from companion.config.sections.flight_log import FlightLogConfig
from companion.config.sections.link import LinkConfig
from companion.config.sections.mission import MissionConfig
from companion.config.sections.sim import SimConfig
from companion.config.sections.text_log import TextLogConfig
from companion.config.sections.vision import VisionConfig
from companion.config.sections.waves import WavesConfig
from companion.config.sections.wind import WindConfig

__all__ = ["Config"]


@dataclass(frozen=True, kw_only=True)
class Config:
    """The effective configuration of one process. Sections are TOML tables of the same name:
    ``[logging]`` is the process's text log (:class:`TextLogConfig`), ``[logs]`` the flight log
    (:class:`FlightLogConfig`)."""

    logging: TextLogConfig = field(default_factory=TextLogConfig)
    link: LinkConfig = field(default_factory=LinkConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    vision: VisionConfig = field(default_factory=VisionConfig)
    waves: WavesConfig = field(default_factory=WavesConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    mission: MissionConfig = field(default_factory=MissionConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    logs: FlightLogConfig = field(default_factory=FlightLogConfig)
    wind: WindConfig = field(default_factory=WindConfig)
