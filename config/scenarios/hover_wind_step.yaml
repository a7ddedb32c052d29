# Hover at 1 m; at t = 10 s a steady wind of 0.6 m/s^2 (48 mN on the 80 g vehicle) sets in:
# the integral state z and the estimators b1, b2 take it up (L b with L = I, Section 3).
include: ../sitl.yaml
controller:
  disturbance_bound_m_s2: 0.7
trajectory:
  kind: hover
plant:
  initial_position_m: [0.0, 0.0, -1.0]
  disturbance_steps:
    - t_s: 10.0
      accel_m_s2: [0.6, -0.4, 0.0]
sim:
  duration_s: 40.0
  name: hover_wind_step
