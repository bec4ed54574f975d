"""Perception: RGB-D frames -> point clouds -> orthographic heightmaps (paper section 3.4.1),
network-input normalisation, push-change detection (PDD, eqs 44-45), and camera-to-robot
calibration."""
