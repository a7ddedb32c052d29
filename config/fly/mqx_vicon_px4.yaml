# The paper's setup, first flight: a Blade mQX (PX4-style offboard: body rates and collective
# thrust in SET_ATTITUDE_TARGET), a Vicon system read through libmotioncapture, a SiK-class radio
# pair at 57600 baud. Copy this file, change what the CHANGE lines name, then:
#   gcs-hybrid fly my_setup.yaml --dry-run        # GO / NO-GO, never arms (README "Flying the real vehicle")
#   gcs-hybrid fly my_setup.yaml                  # this file: a hover at 1 m for 20 s, then landing
#   gcs-hybrid fly my_setup.yaml --set trajectory.kind=circle --set flight.duration_s=60
#                                                 # the paper's circle (eq. 57), once the hover is clean
# Against the simulated vehicle first, unchanged: `gcs-hybrid sitl my_setup.yaml --dry-run` (the
# SITL vehicle's emulated mocap stands in for the Vicon and its radio pair for the SiK radio).
# Every key not given here takes its default (gcs_hybrid/config.py); the simulator's sections
# (plant, mocap, sim) are used by `gcs-hybrid sitl` only, but for mocap.rate_hz.
vehicle:                 # the identified mQX (Section 7); CHANGE for another vehicle
  mass_kg: 0.08
  max_thrust_N: 1.37
  max_rate_deg_s: [200.0, 200.0, 300.0]
  lag_pole_hz: 1.5
  thrust_map_normalized: [0.0, 1.0]    # CHANGE: your thrust curve (normalized thrust -> fraction of max_thrust_N)
  thrust_map_fraction: [0.0, 1.0]
gains:                   # Section 7's, but kw (and estimator.jerk_psd below): sweep (c)'s recommendation, README
  kw: 10.0               # the paper's 40 amplifies mocap noise through the 1.5 Hz lag: 59 -> 10 deg/s step-to-step, 2.4 mm either way
  kq: 4.0
  delta: 0.3
  jump_rule: v2          # the rule with Theorem 3's proof; never start it tilted far at rest (README, sweep d)
controller:
  kind: hybrid
  level: full
  rate_hz: 50.0          # the paper's 50 Hz (at most 100)
  h0: 1
trajectory:
  kind: hover            # first flight; `--set trajectory.kind=circle` flies eq. (57)
  radius_m: 1.0          # the circle's radius and 1 rad/s (used by kind circle)
  frequency_hz: 0.15915494309189535
  altitude_m: 1.0
  center_m: [0.0, 0.0]   # CHANGE: the middle of your room in the mocap frame, NED [m]
  takeoff_s: 5.0         # a C4 blend from where the vehicle sits to the reference
  landing_s: 5.0
  yaw_deg: 0.0
flight:
  duration_s: 20.0       # of the reference after the takeoff
  geofence_min_m: [-1.8, -1.8, -2.6]   # CHANGE: a 4 x 4 x 3 m room, 0.2 m inside the walls and ceiling (NED: z up is negative)
  geofence_max_m: [1.8, 1.8, 0.3]      # the floor is z = 0; 0.3 m below it allows for the mocap origin's height
  floor_z_m: -0.04                     # CHANGE: the z the mocap reads for the vehicle at rest on the floor (its pivot above the floor); the landing ends there, the dry run measures it (on_floor)
  mocap_timeout_s: 0.5
  status_hz: 2.0
  min_battery_v: 3.3     # 1S under load: below it for 2 s in flight, a controlled landing
  battery_sag_v: 0.4     # GO before arming needs min_battery_v + this at rest (the hover's drop)
  dry_run_s: 3.0         # how long --dry-run watches the link and the mocap
  max_rest_tilt_deg: 20.0
  attitude_tolerance_deg: 5.0          # mocap attitude against the vehicle's own ATTITUDE
  compare_heading: false               # the vehicle's heading is its own, not the mocap's (no pose forwarded); vertical only
link:
  url: serial:/dev/ttyUSB0:57600       # CHANGE: the radio's device and baud (Linux /dev/ttyUSB0, macOS /dev/cu.usbserial-*)
  autopilot: px4
  target_system: 1                     # CHANGE: the vehicle's MAV_SYS_ID
  forward_mocap: none                  # ODOMETRY at 50 Hz alone needs 2.6 times this radio: the vehicle's own AUTO.LAND descends without position
  radio_baud: 0                        # the budget check at the url's baud (0); the stream must fit half of it (budget_margin)
  budget_margin: 0.5
  signing_key_file: null               # CHANGE: a 32-byte key file, the same as the vehicle's, to sign the link
  command_retries: 5                   # a radio loses more than loopback
mocap_input:
  source: motioncapture                # libmotioncapture (pip install motioncapture)
  backend: vicon
  hostname: 192.168.1.10               # CHANGE: the Vicon Tracker / Nexus host
  rigid_body: mqx                      # CHANGE: the subject's name in Tracker, exactly
  frame: zup                           # Vicon's world is Z-up (x forward, y left); the dry run says NO-GO if this is wrong
  time_base: receive                   # libmotioncapture gives no capture time stamp
  latency_s: 0.008                     # CHANGE: Tracker's reported latency plus the network (the dry run measures jitter, not this)
  max_latency_s: 0.25
estimator:
  jerk_psd: 10.0         # with kw 10 (sweep c): a smoother velocity estimate, the same tracking
  position_noise_m: 0.0005             # Vicon in a small room: about 0.5 mm
# The simulated vehicle and its emulated mocap, for `gcs-hybrid sitl` with this file
# (`fly` uses only mocap.rate_hz).
plant:
  initial_position_m: [0.0, 1.0, -1.0]  # on the floor under here (start_on_floor)
  initial_yaw_deg: 30.0                 # placed 30 deg off the room's x axis
  telemetry:                            # what a PX4 TELEM port streams in its radio mode, about
    sys_status_hz: 1.0
    extended_sys_state_hz: 2.0
    attitude_hz: 10.0
    attitude_quaternion_hz: 0.0
    local_position_ned_hz: 0.0
    attitude_target_hz: 0.0
  radio:
    loss: 0.01
mocap:                                  # rate_hz: what the dry run's mocap_rate and mocap_jitter rows expect
  rate_hz: 100.0                       # CHANGE: your Vicon's frame rate (also the SITL emulation's)
  latency_s: 0.008
  output_frame: zup
  pivot_height_m: 0.04                  # the emulated rigid body's pivot above the vehicle's centre (flight.floor_z_m -0.04)
