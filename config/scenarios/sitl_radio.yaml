# The paper's experiment (sitl_paper.yaml) flown over a radio: `gcs-hybrid sitl` opens a
# pseudo-terminal pair in the run directory (RUN_DIR/radio.tty; the device named in link.url is
# not used) and the plant talks through an emulated SiK-class radio pair at the URL's baud
# (plant.radio: SiK's defaults, 1% of air packets lost each way). The vehicle streams only what a
# radio can carry next to 50 Hz setpoints: the link budget is checked in preflight.
include: sitl_paper.yaml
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
