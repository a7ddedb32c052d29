# A fast figure-eight: p_d = [a sin(w t), (a/2) sin(2 w t), -h0], w = 2 pi 0.2 rad/s (a 5 s lap,
# against the paper circle's 6.3 s): peak acceleration 17/8 a w^2 = 3.4 m/s^2, and the thrust bound
# of eq. (59) is 1.33 N, just inside the mQX's 1.37 N.
include: ../sitl.yaml
trajectory:
  kind: figure8
  frequency_hz: 0.2
plant:
  initial_position_m: [0.0, 0.0, -1.0]
sim:
  duration_s: 40.0
  name: figure8_fast
