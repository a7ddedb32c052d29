# Global convergence: the vehicle starts upside down (roll 175 deg, pitch 10 deg) high above the
# hover point. Eq. (13) keeps T = m |mu| while it flips, so it first falls; there is room below.
include: ../sitl.yaml
trajectory:
  kind: hover
  altitude_m: 30.0
plant:
  initial_position_m: [0.0, 0.0, -30.0]
  initial_roll_deg: 175.0
  initial_pitch_deg: 10.0
sim:
  duration_s: 60.0
  name: upside_down
