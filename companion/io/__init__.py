"""The imperative shell: MAVLink link, camera sources, clocks, logging, flight logs."""
