"""zerotilt's software-in-the-loop world: PX4-like autopilot, drone, wind, boat, waves and camera.

The companion never imports this package; the simulator may use the companion's records and config.
"""
