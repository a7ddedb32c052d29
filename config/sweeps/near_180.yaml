# (b) Robustness near 180 deg: starts within 5 deg of a 180 deg yaw error on the paper's circle,
# with the paper's mocap noise (0.5 mm / 0.2 deg / 20 ms), flown by the hybrid law (hysteresis
# delta = 0.3) and by discontinuous quaternion feedback (h = sign(eta1)): jumps of h (sign
# switches of the attitude error) and the time to converge.
# gcs-hybrid sweep config/sweeps/near_180.yaml
base: ../scenarios/paper_yaw175_hpos.yaml
samples: 500
seed: 2
chunk_size: 500
set:
  sim.duration_s: 20.0
grid:
  controller.kind: [hybrid, discontinuous]
attitude: {axis: [0.0, 0.0, 1.0], angle_deg: [175.0, 185.0]}
random:
  controller.h0: {choice: [-1, 1]}
  mocap.seed: {integers: [0, 1000000]}
