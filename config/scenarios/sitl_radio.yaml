# The paper's experiment (sitl_paper.yaml) flown over a radio: `gcs-hybrid sitl` opens a
# pseudo-terminal pair in the run directory (RUN_DIR/radio.tty; the device named in link.url is
# not used) and the plant talks through an emulated SiK-class radio pair at the URL's baud
# (plant.radio: SiK's defaults, 1% of air packets lost each way). The vehicle streams only what a
# radio can carry next to 50 Hz setpoints: the link budget is checked in preflight.
# The gains are the ones the README recommends for a real flight (config/fly/mqx_vicon_px4.yaml):
# over a lossy radio a lost or late setpoint holds the last rate command for another period, and
# the paper's kw 40 makes those commands noisy (59 deg/s step to step). Measured over this radio
# with a busy core, 10 flights each: RMS error after 10 s 7.0-12.5 mm, single excursions to
# 42 mm, with kw 40; 3.4-9.1 mm, at most 20 mm, with kw 10 and jerk_psd 10.
include: sitl_paper.yaml
gains:
  kw: 10.0
estimator:
  jerk_psd: 10.0
link:
  url: serial:radio:57600
  forward_mocap: none  # ODOMETRY at 50 Hz alone would need 2.6 times this radio
plant:
  telemetry:
    sys_status_hz: 1.0
    extended_sys_state_hz: 2.0
    attitude_hz: 10.0
    attitude_quaternion_hz: 0.0
    local_position_ned_hz: 0.0
    attitude_target_hz: 0.0
  radio:
    loss: 0.01
sim:
  name: sitl_radio
