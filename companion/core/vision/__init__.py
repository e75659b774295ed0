"""AprilTag detection, PnP pose, camera model, deck pose in the world frame."""
