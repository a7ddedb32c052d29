# A quick look (well under a minute on 2 cores): 40 random starts of the identified mQX (rate
# plant with its limits and 1.5 Hz lag, mocap noise and latency), hovering 30 m up, 20 s each.
# gcs-hybrid sweep config/sweeps/quick.yaml
base: ../scenarios/upside_down.yaml
samples: 40
seed: 0
chunk_size: 20
set:
  sim.duration_s: 20.0
  plant.floor: false          # the altitude lost is measured, not stopped by the floor
attitude: uniform             # uniform on SO(3)
random:
  plant.initial_position_m: {ball: 2.0}     # within 2 m of the hover point
  plant.initial_velocity_m_s: {ball: 1.0}   # up to 1 m/s
  controller.h0: {choice: [-1, 1]}
  mocap.seed: {integers: [0, 1000000]}
