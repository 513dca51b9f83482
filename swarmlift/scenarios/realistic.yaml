# Paper case 1 flown by real vehicles, with estimates and radio links as they are.
extends: case1_obstacle.yaml
name: realistic
description: >-
  Case 1 with multirotor vehicles, noisy GNSS-grade estimates and a radio link with
  20 ms of latency and 1 % loss each way.
vehicle:
  model: multirotor
  # the PX4 SITL Iris (1.5 kg quadrotor, models/iris/iris.sdf): inertia and arm
  inertia: [0.029125, 0.029125, 0.055225]
  arm_length: 0.25
  thrust_to_weight: 2.0            # a loaded transport multirotor: twice its hover thrust
  motor_time_constant: 0.03        # 30 ms: first-order response of 10-inch propellers
  attitude_time_constant: 0.15     # PX4's default attitude gain MC_ROLL_P = MC_PITCH_P = 6.5
  max_body_rate: 3.84              # PX4's default MC_ROLLRATE_MAX = 220 deg/s
estimate:
  # a GNSS receiver fused with the IMU: velocity to 0.05 m/s (u-blox M8 datasheet), position
  # jitter of 0.1 m, and a bias that wanders about 0.25 m over the 150 s of the mission
  position_noise: 0.1
  velocity_noise: 0.05
  position_bias_walk: 0.02
  seed: 1
links:
  # a mesh radio hop (802.15.4 or Wi-Fi) at 100 Hz: 20 ms late, 1 % of the packets lost
  state_latency: 0.02
  command_latency: 0.02
  state_loss: 0.01
  command_loss: 0.01
  seed: 1
