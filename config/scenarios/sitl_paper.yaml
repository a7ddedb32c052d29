# The main job (`gcs-hybrid sitl`): the paper's experiment flown over UDP MAVLink against the SITL
# vehicle. The vehicle sits on the floor under the circle's start with 175 deg of yaw from R_d = I;
# it takes off along a 5 s C4 blend into the circle of eq. (57) (h0 = -1), flies it for 60 s,
# lands in 5 s and disarms.
include: ../sitl.yaml
link:
  forward_mocap: odometry   # the vehicle's own AUTO.LAND then holds position (PX4 EKF2 fuses it)
controller:
  h0: -1
trajectory:
  takeoff_s: 5.0
  landing_s: 5.0
plant:
  initial_position_m: [0.0, 1.0, 0.0]
  initial_yaw_deg: 175.0
flight:
  duration_s: 60.0
sim:
  duration_s: 75.0
  name: sitl_paper
