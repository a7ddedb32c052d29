# (a) Global convergence against the baselines: 10,000 random starts of the identified mQX (rate
# plant with its limits and 1.5 Hz lag, mocap noise and latency), hovering 30 m up, each flown by
# the hybrid law and by each baseline: the fraction converged within 20 s and 60 s, the worst
# convergence time, the altitude lost.
# gcs-hybrid sweep config/sweeps/random_starts.yaml   (--limit 400 for a first look)
base: ../scenarios/upside_down.yaml
samples: 10000
seed: 1
chunk_size: 1000
set:
  sim.duration_s: 60.0
  plant.floor: false          # the altitude lost is measured, not stopped by the floor
grid:
  controller.kind: [hybrid, geometric, cascade, discontinuous]
attitude: uniform             # uniform on SO(3)
random:
  plant.initial_position_m: {ball: 2.0}
  plant.initial_velocity_m_s: {ball: 1.0}
  controller.h0: {choice: [-1, 1]}
  mocap.seed: {integers: [0, 1000000]}
