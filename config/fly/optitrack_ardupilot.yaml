# A second common setup, first flight: an ArduPilot Copter (GUIDED_NOGPS: body rates and thrust in
# SET_ATTITUDE_TARGET) over a Wi-Fi telemetry bridge (UDP), an OptiTrack system (Motive) read
# through libmotioncapture. Copy this file, change what the CHANGE lines name, then:
#   gcs-hybrid fly my_setup.yaml --dry-run        # GO / NO-GO, never arms (README "Flying the real vehicle")
#   gcs-hybrid fly my_setup.yaml                  # this file: a hover at 1 m for 20 s, then landing
#   gcs-hybrid fly my_setup.yaml --set trajectory.kind=circle --set flight.duration_s=60
# On the vehicle (ArduPilot parameters): GUID_OPTIONS bit 3 set (8: the thrust field is a thrust,
# not a climb rate; the ground station reads it before arming and refuses without it);
# VISO_TYPE 1, EK3_SRC1_POSXY/POSZ/YAW 6 (ExternalNav) so that its own LAND holds position from the
# forwarded pose; SYSID_MYGCS 255 (this ground station's link.source_system).
# The SITL vehicle speaks PX4 only: `gcs-hybrid sitl my_setup.yaml --dry-run --set link.autopilot=px4`
# tries the rest of this file against it (its emulated mocap stands in for the OptiTrack, Y-up).
# Every key not given here takes its default (gcs_hybrid/config.py); the simulator's sections
# (plant, mocap, sim) are used by `gcs-hybrid sitl` only, but for mocap.rate_hz.
vehicle:                 # CHANGE: your vehicle (these are the mQX's identified values)
  mass_kg: 0.08
  max_thrust_N: 1.37
  max_rate_deg_s: [200.0, 200.0, 300.0]
  lag_pole_hz: 1.5
  thrust_map_normalized: [0.0, 1.0]    # CHANGE: MOT_THST_EXPO makes ArduPilot's thrust curve non-linear
  thrust_map_fraction: [0.0, 1.0]
gains:                   # Section 7's, but kw (and estimator.jerk_psd below): sweep (c)'s recommendation, README
  kw: 10.0               # the paper's 40 amplifies mocap noise through the 1.5 Hz lag: 59 -> 10 deg/s step-to-step, 2.4 mm either way
  kq: 4.0
  delta: 0.3
  jump_rule: v2          # the rule with Theorem 3's proof; never start it tilted far at rest (README, sweep d)
controller:
  kind: hybrid
  level: full
  rate_hz: 50.0
  h0: 1
trajectory:
  kind: hover
  radius_m: 1.0
  frequency_hz: 0.15915494309189535
  altitude_m: 1.0
  center_m: [0.0, 0.0]   # CHANGE: the middle of your room in the mocap frame, NED [m]
  takeoff_s: 5.0
  landing_s: 5.0
  yaw_deg: 0.0
flight:
  duration_s: 20.0
  geofence_min_m: [-1.8, -1.8, -2.6]   # CHANGE: a 4 x 4 x 3 m room, 0.2 m inside the walls and ceiling
  geofence_max_m: [1.8, 1.8, 0.3]
  floor_z_m: -0.04                     # CHANGE: the z the mocap reads for the vehicle at rest on the floor (its pivot above the floor); the landing ends there, the dry run measures it (on_floor)
  mocap_timeout_s: 0.5
  status_hz: 2.0
  min_battery_v: 3.3     # CHANGE for your pack: per cell under load x cells (1S here); below it for 2 s in flight, a controlled landing
  battery_sag_v: 0.4     # GO before arming needs min_battery_v + this at rest (the hover's drop)
  dry_run_s: 3.0
  max_rest_tilt_deg: 20.0
  attitude_tolerance_deg: 5.0
  compare_heading: false # true once the vehicle's heading is the forwarded pose's (EK3_SRC1_YAW 6, after it fused)
link:
  url: udpin:0.0.0.0:14550             # CHANGE: the telemetry bridge's port (ESP8266/ESP32 MAVLink bridges send to 14550)
  autopilot: ardupilot
  target_system: 1                     # CHANGE: the vehicle's SYSID_THISMAV
  forward_mocap: vision_position_estimate   # what ArduPilot's EKF3 fuses with VISO_TYPE 1
  radio_baud: 0                        # Wi-Fi: no radio budget (set the bridge's serial baud to check that hop)
  signing_key_file: null
mocap_input:
  source: motioncapture
  backend: optitrack
  hostname: 192.168.1.20               # CHANGE: the Motive PC (Motive: Streaming, NatNet, unicast or multicast)
  rigid_body: quad                     # CHANGE: the rigid body's name in Motive, exactly
  frame: yup                           # Motive streams Y-up by default (x forward, y up, z right); zup if you set "Up Axis: Z"
  time_base: receive
  latency_s: 0.01                      # CHANGE: Motive's reported system latency plus the network
  max_latency_s: 0.25
estimator:
  jerk_psd: 10.0         # with kw 10 (sweep c): a smoother velocity estimate, the same tracking
  position_noise_m: 0.0005
# The simulated vehicle and its emulated mocap, for `gcs-hybrid sitl` with this file
# (`fly` uses only mocap.rate_hz).
plant:
  initial_position_m: [0.0, 1.0, -1.0]  # on the floor under here (start_on_floor)
  initial_yaw_deg: 30.0
mocap:                                  # rate_hz: what the dry run's mocap_rate and mocap_jitter rows expect
  rate_hz: 120.0                       # CHANGE: your OptiTrack's frame rate (also the SITL emulation's)
  latency_s: 0.01
  output_frame: yup
  pivot_height_m: 0.04                  # the emulated rigid body's pivot above the vehicle's centre (flight.floor_z_m -0.04)
