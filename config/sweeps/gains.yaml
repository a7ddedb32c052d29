# (c) Gains for a real flight: a kw x kq x estimator grid on the identified mQX with mocap noise
# and latency, flying the paper's circle from small errors: tracking RMS against the chatter of
# the rate command (step-to-step RMS), whose Pareto front names the gains to fly.
# gcs-hybrid sweep config/sweeps/gains.yaml
base: ../sitl.yaml
samples: 8
seed: 3
chunk_size: 48
set:
  sim.duration_s: 30.0
grid:
  gains.kw: [10.0, 20.0, 30.0, 40.0]
  gains.kq: [2.0, 4.0, 8.0]
  estimator.jerk_psd: [10.0, 30.0, 100.0]
  controller.level: [kinematic, full]
random:
  plant.initial_position_m: {ball: 0.2}
  mocap.seed: {integers: [0, 1000000]}
