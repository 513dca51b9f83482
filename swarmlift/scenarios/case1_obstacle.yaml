# Paper case 1: one obstacle point on the way.
extends: nominal.yaml
name: case1_obstacle
description: The nominal mission with an obstacle point at [6, 11, 10] m.
world:
  obstacles: [[6.0, 11.0, 10.0]]
