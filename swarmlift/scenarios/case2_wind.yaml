# Paper case 2: a gust on the payload, F = A sin(2 pi f (t - 50)) d for 50 <= t <= 60 s.
extends: nominal.yaml
name: case2_wind
description: The nominal mission with a 20 N, 0.5 Hz gust along (1, -1, 0) from 50 to 60 s.
world:
  wind: {amplitude: 20.0, frequency: 0.5, direction: [1.0, -1.0, 0.0], start: 50.0, end: 60.0}
