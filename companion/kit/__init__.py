"""The operator's field tools: print the landing pad, check a camera, calibrate it.

* :mod:`companion.kit.pad`: the configured tag layout drawn at true scale (PDF, PNG, SVG);
* :mod:`companion.kit.camera_check`: detection rate, frame rate and latency of a real camera;
* :mod:`companion.kit.calibrate`: chessboard or ChArUco calibration into a ROS camera_info YAML;
* :mod:`companion.kit.cli`: the ``zerotilt pad`` and ``zerotilt camera`` commands.
"""
