# Where each law holds on `realistic` with the scenario's own obstacle sensing (7 m): the payload's
# lower half passes out of every agent's reach (docs/laws.md); 40 cases a cell.
extends: envelope_realistic
name: envelope_realistic_7m
description: the four cases, both laws; every model of the realistic scenario, obstacles sensed to 7 m
cases: 320
vary:
  control.detection_radius: 7.0
