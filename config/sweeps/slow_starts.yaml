# (d) Slow and inverted starts: tilts of 130-180 deg about x (the long-way side of the hysteresis
# included, h0 either way), at rest 30 m up, at the full level: kq x the hysteresis width delta x
# the full level's jump rule (gains.jump_rule; bounded and guarded with jump_v2_bound = 4 k = 12,
# the drop of V2 at a jump from the undesired equilibrium): convergence time and altitude lost.
# The kinematic level ignores the jump rule (it keeps eq. 26): fly it with controller.level:
# kinematic in `set` and without the gains.jump_rule axis.
# gcs-hybrid sweep config/sweeps/slow_starts.yaml --workers 2   (4,800 flights of 90 s: 906 CPU-s,
# 27 min 49 s on 2 cores loaded by other work, load average 3-14; chunks of 1,200 flights)
base: ../scenarios/upside_down.yaml
samples: 200
seed: 4
chunk_size: 1200
set:
  sim.duration_s: 90.0
  plant.floor: false
  controller.level: full
  gains.jump_v2_bound: 12.0
grid:
  gains.kq: [4.0, 8.0]
  gains.delta: [0.1, 0.3, 0.5]
  gains.jump_rule: [v2, paper, bounded, guarded]
attitude: {axis: [1.0, 0.0, 0.0], angle_deg: [130.0, 180.0]}
random:
  controller.h0: {choice: [-1, 1]}
  mocap.seed: {integers: [0, 1000000]}
