# The paper's experiment (Section 7): the circle of eq. (57), R_d = I, the vehicle hovering at the
# circle's start with 185 deg of yaw from the desired orientation, h(0,0) = -1.
include: ../sitl.yaml
controller:
  h0: -1
plant:
  initial_yaw_deg: 185.0
sim:
  duration_s: 60.0
  name: paper_yaw185_hneg
