"""The real-time driver's frame socket: rendered frames arrive in order, rendered off the event loop,
no earlier than their capture time plus the configured latency."""

from __future__ import annotations

import asyncio

import pytest

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from companion.io.frame_wire import CameraImage, FrameDecoder
from sitl_sim.realtime import RealtimeSitl


def _config(camera_mode: str) -> Config:
    data = config_to_mapping(Config())
    data["camera"].update(
        {"width_px": 640, "height_px": 360, "fx_px": 470.0, "fy_px": 470.0, "cx_px": 320.0, "cy_px": 180.0}
    )
    data["sim"].update(
        {
            "camera_mode": camera_mode,
            "mavlink_bind_port": 0,
            "mavlink_remote_port": 9,  # discard: nobody listens, telemetry is not under test here
            "frame_port": 0,
            "start_alt_m": 3.0,
            "boat_pos_ned_m": [0.0, 0.0, 0.0],
            "wind_mean_m_s": 0.0,
            "camera_drop_prob": 0.0,
        }
    )
    return config_from_mapping(data)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("camera_mode", ["image", "pose"])
async def test_frames_arrive_in_order_after_their_latency(camera_mode: str) -> None:
    cfg = _config(camera_mode)
    stop = asyncio.Event()
    async with RealtimeSitl(cfg) as sitl:
        task = asyncio.create_task(sitl.run(stop))
        reader, writer = await asyncio.open_connection(*sitl.frame_address)
        decoder = FrameDecoder()
        got: list[tuple[object, float]] = []
        try:
            async with asyncio.timeout(20.0):
                while len(got) < 30:
                    chunk = await reader.read(1 << 20)
                    assert chunk, "frame socket closed"
                    now_s = sitl.sim_time_now_s()
                    got.extend((msg, now_s) for msg in decoder.feed(chunk))
        finally:
            writer.close()
            stop.set()
            await task
    t_caps = [m.t_capture_s if isinstance(m, CameraImage) else m.t_s for m, _ in got]  # type: ignore[attr-defined]
    assert t_caps == sorted(t_caps)
    for msg, arrived_s in got:
        t_cap = msg.t_capture_s if isinstance(msg, CameraImage) else msg.t_s  # type: ignore[attr-defined]
        assert arrived_s >= t_cap + cfg.sim.camera_latency_s - 4 * cfg.sim.camera_latency_jitter_s
        if camera_mode == "image":
            assert isinstance(msg, CameraImage)
            assert msg.image.shape == (360, 640)
            assert msg.image.std() > 5.0  # a pad and a sea, not a blank frame
    assert decoder.skipped_bytes == 0
    assert sitl.counters.render_errors == 0
