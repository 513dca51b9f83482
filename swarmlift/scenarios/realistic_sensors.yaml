# `realistic` with the two sensors the robust law needs (docs/laws.md): obstacles to 15 m, as a
# small lidar sees them, and the neighbours measured by each agent's own relative sensor.
extends: realistic.yaml
name: realistic_sensors
description: >-
  The realistic scenario with obstacles detected to 15 m and the neighbours measured (0.1 m
  per axis) rather than broadcast.
control:
  detection_radius: 15.0
estimate:
  neighbours: measured
  relative_noise: 0.1
