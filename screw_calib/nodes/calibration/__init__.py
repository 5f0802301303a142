"""
The ``calibrate`` executable's run, by concern (``screw_calib.nodes.calibrate`` is its CLI).

``options`` (what a run is told, light to import), ``session`` (the phases in order on the
nodes of one process), ``mock_process`` (the mock arm child), ``outputs`` (the files written
into the output folder) and ``progress`` (the live line while the arm moves). Nothing is
imported here, so the command line parses without loading ROS.
"""
