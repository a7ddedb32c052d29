# The base configuration: the identified Blade mQX, Section 7's gains, the paper's circle (eq. 57).
# Every key is listed with its default; scenarios include this file and override what they change.
vehicle:
  mass_kg: 0.08
  max_thrust_N: 1.37
  max_rate_deg_s: [200.0, 200.0, 300.0]
  lag_pole_hz: 1.5
  inertia_kg_m2: [6.0e-5, 6.0e-5, 1.1e-4]   # torque model only; not identified in the paper
  thrust_map_normalized: [0.0, 1.0]
  thrust_map_fraction: [0.0, 1.0]
  gravity_m_s2: 9.81
gains:                 # Section 7, plus beta, kq, delta, alpha (see GainsConfig for why)
  kV0: 0.01
  kz: 0.3
  kp: 3.0
  kv: 6.0
  k: 3.0
  K: 1.0
  kw: 40.0
  kb1: 1.0
  kb2: 1.0
  kq: 4.0
  beta: 3.0
  delta: 0.3
  alpha: 0.5
  saturation: atan
controller:
  level: full          # full: rate command through the identified lag; kinematic: w1
  rate_hz: 50.0        # the paper's 50 Hz
  h0: 1
  disturbance_bound_m_s2: 0.5
  compensate_latency: true
  compensate_lag: true
  rate_source: model
trajectory:
  kind: circle
  radius_m: 1.0
  frequency_hz: 0.15915494309189535   # 1/(2 pi): 1 rad/s
  altitude_m: 1.0
  center_m: [0.0, 0.0]
  start_s: 0.0
  takeoff_s: 0.0
  land_at_s: null
  landing_s: 5.0
  yaw_deg: 0.0
  yaw_rate_deg_s: 0.0
plant:
  model: rate
  physics_rate_hz: 1000.0
  saturate: true
  lag: true
  floor: true
  thrust_efficiency: 1.0
  initial_position_m: [0.0, 1.0, -1.0]   # the circle's start, p_d(0)
  initial_velocity_m_s: [0.0, 0.0, 0.0]
  initial_yaw_deg: 0.0
  initial_pitch_deg: 0.0
  initial_roll_deg: 0.0
  initial_rates_deg_s: [0.0, 0.0, 0.0]
  disturbance_m_s2: [0.0, 0.0, 0.0]
  disturbance_steps: []
  # The real-time MAVLink vehicle (sitl-plant) only; the lockstep simulator ignores these.
  mavlink_url: udpout:127.0.0.1:14540   # PX4 SITL's offboard link: sends there, takes commands on that socket (or serial:PATH:BAUD)
  mocap_url: udpout:127.0.0.1:14541     # ATT_POS_MOCAP goes here
  system_id: 1
  inject_file: null                     # datagrams to inject at vehicle times (JSON lines: t, to: link|mocap|vehicle, hex)
  offboard_loss_timeout_s: 1.0          # PX4's COM_OF_LOSS_T: then AUTO.LAND
  gcs_timeout_s: 10.0                   # PX4's COM_DL_LOSS_T: no GCS HEARTBEAT -> AUTO.LAND; or exit if disarmed
  position_valid_s: 5.0                 # PX4's EKF2_NOAID_TOUT: a forwarded mocap pose keeps the position
  start_on_floor: true                  # at rest on the floor below initial_position_m
  state_log_hz: 100.0                   # true-state CSV in the log directory
  pass_idle_steps: true                 # simulated time: skip physics steps where nothing is due (same logs); false: run each
  telemetry:                            # stream rates [Hz], 0 = off (HEARTBEAT is always 1 Hz)
    sys_status_hz: 1.0
    extended_sys_state_hz: 2.0
    attitude_hz: 50.0
    attitude_quaternion_hz: 50.0
    local_position_ned_hz: 30.0
    attitude_target_hz: 10.0
  link:                                 # uplink: ground station -> vehicle; downlink: back
    uplink_loss: 0.0                    # probability a datagram is lost
    downlink_loss: 0.0
    uplink_latency_s: 0.0               # extra latency
    downlink_latency_s: 0.0
    outages_s: []                       # [[start, end], ...] [s, vehicle time]: all lost
    uplink_outages_s: []                # the same, ground station -> vehicle only (a silent station)
    seed: 0
  wind:                                 # NED; pushes with drag_per_mass_1_s * wind [m/s^2]
    velocity_m_s: [0.0, 0.0, 0.0]       # constant part
    gust_m_s: 0.0                       # gust standard deviation per axis (Gauss-Markov)
    gust_time_constant_s: 1.0
    drag_per_mass_1_s: 0.3
    seed: 0
  radio:                                # with mavlink_url serial:PATH:BAUD: the emulated SiK radio pair
    air_speed_kbps: 64.0                # SiK defaults: AIR_SPEED 64, ECC 0 (packets hold whole frames)
    ecc: false
    packet_bytes: 248                   # largest air packet's data (252 less the trailer)
    buffer_bytes: 1850                  # the radio's serial buffer; bytes past it are dropped
    latency_s: 0.005                    # added to each packet's serial and air times (assumed)
    jitter_s: 0.01                      # plus up to this, uniform (assumed)
    loss: 0.0                           # probability an air packet is lost, each way
    seed: 0
  battery:                              # the 1S LiPo (gcs_hybrid/sim/battery.py); SYS_STATUS reports it
    capacity_mah: 200.0
    charge: 1.0                         # state of charge at the start, 0..1 (a low battery: 0.05)
    internal_resistance_ohm: 0.15       # cell, wiring and connector (assumed)
    idle_current_a: 0.1                 # flight board and radio, armed or not (assumed)
    hover_current_a: 1.8                # more at the thrust m g, as (T / m g)^1.5 (assumed)
mocap:
  rate_hz: 100.0
  position_noise_m: 0.0005
  attitude_noise_deg: 0.2
  latency_s: 0.02
  dropout_probability: 0.0
  dropouts_s: []
  freezes_s: []          # [[start, end], ...] [s]: the tracker repeats its last pose (a frozen solution)
  seed: 0
  output_frame: ned      # sitl-plant's ATT_POS_MOCAP: ned, zup (x north, y west, z up: Vicon) or yup (OptiTrack)
estimator:
  jerk_psd: 30.0         # (m/s^3)^2/Hz; tuned on the scenarios for 0.5 mm noise (EstimatorConfig)
  position_noise_m: 0.0005
  gate_m: 0.03           # flight: a mocap frame farther than gate_m + gate_sigmas *
  gate_sigmas: 3.0       #   sigma_p from the prediction is rejected (EstimatorConfig)
sim:
  duration_s: 60.0
  logs_dir: logs
  name: run
  state_source: mocap
  rest_s: 0.0            # at rest before t = 0 (a flight's wait on the floor): frames fused, no control
link:                  # the ground station's link to the vehicle (see LinkConfig)
  url: udpin:127.0.0.1:14540      # a radio: serial:/dev/ttyUSB0:57600
  source_system: 255
  source_component: 190
  target_system: 1
  target_component: 1
  autopilot: px4                   # px4 (OFFBOARD) or ardupilot (GUIDED_NOGPS)
  heartbeat_hz: 1.0
  connect_timeout_s: 10.0
  command_timeout_s: 1.0
  command_retries: 3
  setpoint_stream_s: 1.2           # setpoints streamed before OFFBOARD is asked for (PX4: > 1 s)
  radio_baud: 0                    # > 0: check the link budget against this radio
  budget_margin: 0.5
  signing_key_file: null           # MAVLink 2 signing key (32 bytes, or 64 hex characters)
  forward_mocap: none              # none, odometry or vision_position_estimate
  link_timeout_s: 1.0
  max_rtt_s: 0.5                   # GO / NO-GO: longest median TIMESYNC round trip
  offboard_loss_timeout_s: 0.6     # set on the vehicle before arming (PX4 COM_OF_LOSS_T, ArduPilot GUID_TIMEOUT); null: leave it
  relock_unsigned: false           # udpin: a new address may become the vehicle without signing (after link_timeout_s of silence)
mocap_input:           # where the ground station reads the pose (see MocapInputConfig)
  source: mavlink                  # mavlink (ATT_POS_MOCAP / ODOMETRY) or motioncapture
  url: udpin:127.0.0.1:14541
  frame: ned                       # ned, zup or yup
  time_base: vehicle               # vehicle (TIMESYNC-mapped time stamps) or receive (motioncapture: receive)
  latency_s: 0.0                   # with time_base receive: the known mocap latency
  backend: vicon
  hostname: 127.0.0.1
  rigid_body: mqx
  max_speed_m_s: 10.0               # pose gate: faster moves from the last good frame are rejected
  timeout_s: 0.5                   # longest wait for a frame (counted); gate re-anchors after this gap
  connect_timeout_s: 5.0           # motioncapture: longest wait for the backend to connect
  max_latency_s: 0.25              # pose gate: a capture older than this at its receive is stale
  stamp_tolerance_s: 0.02          # pose gate: slack of the clock mapping (stamp_future beyond it)
  source_hosts: [127.0.0.1]        # mavlink: IP addresses the mocap datagrams may come from
  system_id: null                  # mavlink: system id of the pose messages (null: link.target_system)
flight:
  duration_s: 60.0
  geofence_min_m: [-4.0, -4.0, -3.0]
  geofence_max_m: [4.0, 4.0, 0.5]
  mocap_timeout_s: 0.5
  wait_mocap_s: 5.0
  status_hz: 2.0
  min_battery_v: 3.3     # battery voltage under load: take off above it; below it in flight: land
  battery_sag_v: 0.4     # GO / NO-GO before arming, at rest: min_battery_v + this (the hover load's drop)
  preflight_s: 1.0                 # GO / NO-GO checks before arming: observed this long after the first HEARTBEAT
  dry_run_s: 3.0                   # ... and in a --dry-run
  preflight_wait_s: 10.0           # ... then at most this much more while a judged stream is missing
  max_rest_tilt_deg: 20.0          # a vehicle at rest whose mocap attitude is tilted more: NO-GO
  attitude_tolerance_deg: 5.0      # mocap attitude vs the vehicle's ATTITUDE
  compare_heading: true            # false: the vehicle's heading is its magnetometer's (vertical only)
