"""pupil_apriltags detectors are freed without crashing the process (its own __del__ frees the tag
families before the detector that still reads them)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent(
    """
    import gc
    import numpy as np
    from companion.config.sections.camera import CameraConfig
    from companion.config.sections.vision import VisionConfig
    from companion.core.vision.detect import apriltag_detector
    from companion.core.vision.geometry import pad_pose_in_camera
    from sitl_sim.render import PadRenderer

    cam = CameraConfig()
    r, t = pad_pose_in_camera((0.0, 0.0, -4.1), (0.0, 0.05, 0.0), (0, 0, 0), (0.05, 0, 0), cam)
    img = PadRenderer(cam, VisionConfig()).render(r, t)
    img = np.clip(img + np.random.default_rng(0).normal(0, 3, img.shape), 0, 255).astype(np.uint8)
    for _ in range(20):
        det = apriltag_detector(families="tag36h11", quad_decimate=2.0)
        assert len(det.detect(img)) >= 4
        del det
        gc.collect()
    print("freed 20")
    """
)


def test_twenty_detectors_are_freed_after_real_detections() -> None:
    pytest.importorskip("pupil_apriltags")
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, f"exit {done.returncode}: {done.stderr[-2000:]}"
    assert "freed 20" in done.stdout
