# The paper's mission without obstacle, wind or failure: Table 1 plus the values the paper
# leaves open (docs: README "Paper scenario").
name: nominal
description: Transport to [15, 15, 10] m and orient the payload to azimuth -60, elevation 60 deg.
physics:
  n: 7                    # agents
  t_n: 2                  # cable elements per cable
  m_P: 20.0               # kg
  inertia: [291.67, 291.67, 250.0]  # kg m^2, cylinder r 5 m, l 10 m
  m: 1.3                  # kg, agent
  m_t: 0.003              # kg, cable element
  l_free: 1.5             # m, rest length of one spring; L = l_free (t_n + 1) = 4.5 m
  k_t: 10073.0            # N/m
  b_t: 0.1                # N s/m
  c_agent: 1.0            # N s/m, drag on each agent
  c_payload: 1.0          # N s/m, drag on the payload
  g: 9.8                  # m/s^2
  anchor_radius: 5.0      # m, anchors equally spaced on a circle in the body x-y plane
  engine: lumped          # the paper's lumped-mass model; mujoco: MuJoCo (docs/engines.md)
control:
  C_S: [2.0, 2.0, 20.0]
  L_S: 5.0
  beta: 2.0
  Kp: [2.0, 2.0, 4.0]
  Ki: [0.0, 0.0, 0.5]
  Kd: [0.0, 0.0, 8.0]
  C_R: 0.1
  L_R: 1.0
  C_o: 500.0
  L_o: 3.0
  k_z: 2.0                # Eq. 5 (1.0 is marginal when an agent fails)
  sensing_radius: 6.0     # m, neighbours
  detection_radius: 7.0   # m, obstacle points
mission:
  goal: [15.0, 15.0, 10.0]
  azimuth_deg: -60.0
  elevation_deg: 60.0
  duration: 150.0         # s
  start: [0.0, 0.0, 0.0]  # payload CoM at start, level, at rest
world:
  obstacles: []
  wind: null
payload_shape:            # for clearance metrics: cylinder along body z, centred at the CoM
  radius: 5.0
  length: 10.0
sim:
  control_period: 0.01    # s (100 Hz)
  # physics_dt: s, must divide control_period; unset, the engine's own (0.25 ms lumped, 1 ms
  # mujoco: swarmlift.physics_params.default_dt)
  output_rate: 10.0       # Hz, trajectory samples written by the in-process runner
  loss_timeout: 0.5       # s wall clock: an agent silent that long is declared lost
failures: []
