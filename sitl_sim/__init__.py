"""zerotilt's software-in-the-loop world: PX4-like autopilot, drone, wind, boat, waves and camera.

The companion never imports this package; the simulator may use the companion's records and config.

One world (:class:`sitl_sim.world.SitlWorld`: :mod:`~sitl_sim.drone`, :mod:`~sitl_sim.autopilot`,
:mod:`~sitl_sim.wind`, :mod:`~sitl_sim.boat` over :mod:`~sitl_sim.seas`, :mod:`~sitl_sim.contact`,
:mod:`~sitl_sim.camera` over :mod:`~sitl_sim.render`) and two drivers:

- :class:`sitl_sim.lockstep.LockstepSim`: a Python API stepping simulated time, no sockets;
- :class:`sitl_sim.realtime.RealtimeSitl`: wall clock, UDP MAVLink 2 (:mod:`~sitl_sim.mavlink_link`),
  TCP frame socket; ``zerotilt sitl`` (:mod:`~sitl_sim.cli`) runs it as a process.
"""
