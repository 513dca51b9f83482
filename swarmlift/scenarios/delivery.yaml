# A whole delivery: the payload, a 5 m disc 1 m thick, rests on the ground with the agents
# landed beside it; they lift it, carry it through two waypoints with a change of attitude, set
# it down level at the goal and land clear of it (docs/delivery.md). The robust law flies it.
extends: nominal.yaml
name: delivery
description: >-
  Lift off the ground, two waypoints with an attitude change, set down at [20, 10] m, land.
law: robust
law_params:
  payload_radius: 5.0
  payload_length: 1.0
physics:
  inertia: [126.67, 126.67, 250.0]   # kg m^2, a disc of r 5 m, l 1 m, 20 kg
payload_shape:
  radius: 5.0
  length: 1.0
world:
  ground:
    height: 0.0
mission:
  start: [0.0, 0.0, 0.0]    # x, y where it rests; z: on the ground
  lift_off: true
  waypoints:
    - goal: [8.0, 0.0, 6.0]
      azimuth_deg: 0.0
      elevation_deg: 90.0
    - goal: [16.0, 8.0, 7.0]
      azimuth_deg: -60.0
      elevation_deg: 75.0
  goal: [20.0, 10.0, 6.0]
  azimuth_deg: 0.0
  elevation_deg: 90.0
  set_down: true
  duration: 140.0
