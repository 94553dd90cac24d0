"""The ``hopper`` command line: composes robot_link, sim2d and groundstation."""
