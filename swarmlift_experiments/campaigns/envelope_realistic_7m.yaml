# Where each law holds on `realistic` with the scenario's own sensing: obstacles to 7 m (the
# payload's lower half passes out of every agent's reach) and the neighbours where their own
# drifting estimates have them (docs/laws.md); 40 cases a cell.
extends: envelope_realistic
name: envelope_realistic_7m
description: the four cases, both laws; every model of the realistic scenario, its own sensing
cases: 320
vary:
  control.detection_radius: 7.0
  estimate.neighbours: broadcast
  estimate.relative_noise: 0.0
