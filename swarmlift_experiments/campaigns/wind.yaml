# A gust on the payload across its pendulum mode: the cable length 4.5 m gives
# f = sqrt(g / L) / (2 pi) = 0.23 Hz; amplitude up to 20x the paper's 20 N, 10 s from t = 50 s
# (up to 60 N every case ended within 1 m and 5 deg: 300 of 300 at 36420be).
name: wind
description: nominal mission; a 10 s gust of random amplitude and frequency along (1, -1, 0)
base: nominal
seed: 2
cases: 300
vary:
  world.wind:
    amplitude: {uniform: [0.0, 400.0]}
    frequency: {uniform: [0.05, 1.0]}
    direction: [1.0, -1.0, 0.0]
    start: 50.0
    end: 60.0
success:
  final_position_error: 1.0
  final_tilt_error_deg: 5.0
  never_flipped: true
