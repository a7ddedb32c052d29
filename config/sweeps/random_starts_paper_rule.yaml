# (a') The same 10,000 random starts as random_starts.yaml (the same seed and random axes: draw i
# is the same start there and here), flown by the hybrid law with the paper's jump rule
# (eq. 44b, `gains.jump_rule: paper`) and delta 0.1, which sweep (d) found to recover from large
# tilts at rest where the default V2 rule turns the long way. Without the proof of Theorem 3:
# see the README, "Slow and inverted starts".
# gcs-hybrid sweep config/sweeps/random_starts_paper_rule.yaml   (--limit 400 for a first look)
base: ../scenarios/upside_down.yaml
samples: 10000
seed: 1
chunk_size: 1000
set:
  sim.duration_s: 60.0
  plant.floor: false
  controller.kind: hybrid
  gains.jump_rule: paper
  gains.delta: 0.1
attitude: uniform
random:
  plant.initial_position_m: {ball: 2.0}
  plant.initial_velocity_m_s: {ball: 1.0}
  controller.h0: {choice: [-1, 1]}
  mocap.seed: {integers: [0, 1000000]}
