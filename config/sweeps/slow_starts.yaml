# (d) Slow and inverted starts: tilts of 130-180 deg (the long-way side of the hysteresis
# included, h0 either way), hovering 30 m up, over kq and the hysteresis width delta, at both
# levels: convergence time and altitude lost.
# gcs-hybrid sweep config/sweeps/slow_starts.yaml
base: ../scenarios/upside_down.yaml
samples: 200
seed: 4
chunk_size: 100
set:
  sim.duration_s: 90.0
  plant.floor: false
grid:
  gains.kq: [4.0, 8.0]
  gains.delta: [0.1, 0.3, 0.5]
  controller.level: [kinematic, full]
attitude: {axis: [1.0, 0.0, 0.0], angle_deg: [130.0, 180.0]}
random:
  controller.h0: {choice: [-1, 1]}
  mocap.seed: {integers: [0, 1000000]}
