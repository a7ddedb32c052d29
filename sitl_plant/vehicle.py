"""The SITL vehicle: the identified plant, PX4's commander, telemetry, mocap and link, wired
together on the real-time physics grid.

Per physics step k (vehicle time t_k = k / physics_rate_hz): the plant advances to t_k under
the command held since t_(k-1); the input that arrived by t_k is handled; the wind, the commander
(land detector, offboard and data-link loss, disarm on touchdown), mocap captures, telemetry
streams and the state CSV (:data:`gcs_hybrid.runlog.schema.STATE`; it and the tlog flushed every
100 ms of vehicle time) are updated at t_k; then the command for the next
step is chosen (OFFBOARD: the last valid setpoint; AUTO.LAND: the autoland law, holding the
stopping point of when it began while forwarded mocap gives a position; disarmed: motors off).
A setpoint takes effect at the first step after it arrived. Arrival is the kernel's time stamp (see
:mod:`sitl_plant.mavlink_io`), so when this process runs late and catches up on the physics
grid, each setpoint still acts from the step it arrived at rather than from when it was read.
"""

from __future__ import annotations

import gc
import json
import math
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import Config, ConfigError
from gcs_hybrid.estimation.actuator_model import clip_command
from gcs_hybrid.flight.priority import raised_priority
from gcs_hybrid.mavlink.signing import SigningKeyError, read_signing_key
from gcs_hybrid.runlog.schema import STATE
from gcs_hybrid.runlog.tlog import TlogWriter
from gcs_hybrid.runlog.writer import CsvWriter
from gcs_hybrid.sim.dynamics import PlantState, RateCommand, make_plant
from gcs_hybrid.sim.wind import Wind
from sitl_plant.commands import MOTORS_OFF, Setpoint, land_command, stopping_point
from sitl_plant.mavlink_io import UdpSocket, VehicleLink
from sitl_plant.mocap_stream import MocapStream, att_pos_mocap
from sitl_plant.px4_state import Motors, Px4State
from sitl_plant.realtime import RealtimeLoop
from sitl_plant.serial_port import SerialPort, open_transport
from sitl_plant.telemetry import Snapshot, Telemetry

#: The land detector's input: resting on the floor means within this height [m] of it ...
TOUCH_HEIGHT_M = 0.005
#: ... and slower than this [m/s].
TOUCH_SPEED_M_S = 0.05

#: The physics loop's nice decrement where permitted (see gcs_hybrid.flight.priority).
PHYSICS_NICE = 10


def check_sitl_config(cfg: Config) -> None:
    """What the real-time vehicle needs beyond the config's own validation."""
    if cfg.plant.model != "rate":
        raise ConfigError("plant.model: sitl-plant flies the 'rate' plant only "
                          f"(SET_ATTITUDE_TARGET carries body rates), got {cfg.plant.model!r}")


class SitlVehicle:
    """One vehicle on its sockets, logging into ``log_dir``.

    ``exit_when_gcs_gone``: ``stop_reason`` is set (and :meth:`run` returns) once the vehicle is
    disarmed on the floor and its ground station is gone (:meth:`Px4State.exit_reason`: after an
    offboard-loss failsafe, or no GCS HEARTBEAT for ``plant.gcs_timeout_s``), so a plant started
    by a ground station ends as a real vehicle's flight would, and does not outlive it.
    """

    def __init__(self, cfg: Config, log_dir: Path, exit_when_gcs_gone: bool = False) -> None:
        check_sitl_config(cfg)
        self.cfg = cfg
        self.log_dir = Path(log_dir)
        self.exit_when_gcs_gone = exit_when_gcs_gone
        plant_cfg = cfg.plant
        if plant_cfg.start_on_floor:
            x, y, _ = plant_cfg.initial_position_m
            plant_cfg = replace(plant_cfg, initial_position_m=(x, y, 0.0),
                                initial_velocity_m_s=(0.0, 0.0, 0.0),
                                initial_rates_deg_s=(0.0, 0.0, 0.0))
        self.plant = make_plant(cfg.vehicle, plant_cfg, 0.0)
        self.state = self.plant.state
        self.px4 = Px4State(cfg.plant.offboard_loss_timeout_s, landed=self._touching(self.state),
                            gcs_timeout_s=cfg.plant.gcs_timeout_s,
                            position_valid_s=cfg.plant.position_valid_s)
        self.telemetry = Telemetry(cfg, self.px4, 0.0, home=self.state.p)
        self.mocap = MocapStream(cfg.mocap, 0.0)
        self.wind = Wind(cfg.plant.wind) if cfg.plant.wind.enabled else None
        self.setpoint: Setpoint | None = None
        #: Where AUTO.LAND holds the vehicle [m, NED] (None: not landing with a position).
        self.land_hold: np.ndarray | None = None
        self.command: RateCommand = MOTORS_OFF
        self.loop = RealtimeLoop(cfg.plant.physics_rate_hz)
        self._unix0 = time.time()
        self.log_dir.mkdir(parents=True, exist_ok=True)
        (self.log_dir / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
        self.tlog = TlogWriter(self.log_dir / "link.tlog", self._now)
        try:
            key = (read_signing_key(cfg.plant.signing_key_file) if cfg.plant.signing_key_file
                   else None)
        except SigningKeyError as exc:
            raise SigningKeyError(f"plant.signing_key_file: {exc}") from None
        transport = open_transport(cfg.plant)
        #: The emulated radio when the link is serial (its downlink is released every step).
        self.radio = transport if isinstance(transport, SerialPort) else None
        self.link = VehicleLink(transport, cfg.plant.system_id, cfg.plant.link, self.tlog,
                                self._unix_time, signing_key=key, vehicle_time=self._vehicle_time)
        self.mocap_sock = UdpSocket(cfg.plant.mocap_endpoint())
        self.mocap_mav = mavlink.MAVLink(None, srcSystem=cfg.plant.system_id,
                                         srcComponent=mavlink.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY)
        self.mocap_sent = 0
        #: state.csv, flushed on vehicle time: a reader of a running plant's log (a test, a
        #: person) sees all but its last 100 ms.
        self.state_log = CsvWriter(self.log_dir / "state.csv", STATE.columns, self._now)
        self._csv_every = max(1, round(cfg.plant.physics_rate_hz / cfg.plant.state_log_hz))
        self._dt = 1.0 / cfg.plant.physics_rate_hz
        self.stop_reason: str | None = None
        self.priority = "not started"

    # -- wiring -----------------------------------------------------------------------------

    def _unix_time(self, t: float) -> float:
        return self._unix0 + t

    def _now(self) -> float:
        """Vehicle time [s]: that of the last physics step."""
        return self.state.t

    def _vehicle_time(self, monotonic_s: float) -> float:
        return monotonic_s - self.loop.t0

    @staticmethod
    def _touching(state: PlantState) -> bool:
        vx, vy, vz = state.v.tolist()
        return state.p[2] >= -TOUCH_HEIGHT_M and math.hypot(vx, vy, vz) < TOUCH_SPEED_M_S

    def _snapshot(self) -> Snapshot:
        up = self.link.uplink
        return Snapshot(self.state, self.command, self.loop.load,
                        up.lost / up.offered if up.offered else 0.0,
                        self.link.counts.datagrams_rejected)

    def describe(self) -> list[str]:
        """Where it talks and logs, one line each."""
        m = self.cfg.mocap
        return [f"MAVLink {self.link.sock.describe()}, system {self.cfg.plant.system_id}",
                f"mocap ATT_POS_MOCAP {m.rate_hz:g} Hz, frame {m.output_frame}: "
                f"{self.mocap_sock.describe()}",
                f"log dir {self.log_dir}",
                f"physics {self.cfg.plant.physics_rate_hz:g} Hz real time, asking for a "
                f"raised scheduling priority"]

    def step(self, k: int) -> None:
        """Physics step k: advance to t_k and run everything due then."""
        t = k * self._dt
        if self.wind is not None:
            self.plant.set_external_acceleration(self.wind.acceleration(t))
        self.state = self.plant.advance(t, self.command)
        self.link.poll(t, self._handle, max_datagrams=8)  # what arrived by t (read late if need be)
        self.px4.update(t, self._touching(self.state))
        for text in self.px4.pop_texts():
            self.link.send(t, self.telemetry.statustext(text, mavlink.MAV_SEVERITY_WARNING))
        self.command = self._next_command(t)
        self.mocap.on_step(self.state)
        for frame in self.mocap.due(t):
            msg = att_pos_mocap(frame, self.cfg.mocap.output_frame)
            self.mocap_sock.send(bytes(msg.pack(self.mocap_mav)))
            self.mocap_mav.seq = (self.mocap_mav.seq + 1) % 256
            self.mocap_sent += 1
        snap = self._snapshot()
        for msg in self.telemetry.streams(t, snap):
            self.link.send(t, msg)
        self.link.flush(t)
        if self.radio is not None:
            self.radio.service()
        if k % self._csv_every == 0:
            self._write_row()
        self.state_log.poll()
        self.tlog.poll()
        if self.exit_when_gcs_gone:
            self.stop_reason = self.px4.exit_reason(t)
            if self.stop_reason is not None:
                # A last HEARTBEAT (a ground station that hears the vehicle again sees the
                # disarm) and a last state row (the log ends with the state it stopped in).
                self.link.send(t, self.telemetry.message("HEARTBEAT", t, snap))
                self.link.flush(t)
                if k % self._csv_every != 0:
                    self._write_row()

    def _next_command(self, t: float) -> RateCommand:
        motors = self.px4.motors()
        if motors != Motors.LAND:
            self.land_hold = None
        if motors == Motors.OFFBOARD and self.setpoint is not None:
            return self.setpoint.command
        if motors == Motors.LAND:
            if not self.px4.position.valid(t):
                return land_command(self.cfg.vehicle, self.state, None)
            if self.land_hold is None:
                self.land_hold = stopping_point(self.state)
            return land_command(self.cfg.vehicle, self.state, self.land_hold)
        return MOTORS_OFF

    def on_input(self) -> None:
        """Datagrams are readable: handle them now (vehicle time)."""
        t = self.loop.now()
        self.link.poll(t, self._handle, max_datagrams=8)  # a few at a time: steps stay on time
        self.link.flush(t)
        self.mocap_sock.receive(64)  # udpin mocap: learn the peer; its input is not used

    def _handle(self, t: float, msg: mavlink.MAVLink_message) -> str | None:
        response = self.telemetry.handle(t, msg, self._snapshot())
        for reply in response.replies:
            self.link.send(t, reply)
        if response.setpoint is not None:
            self.setpoint = response.setpoint
        return response.reason

    def _write_row(self) -> None:
        s, c = self.state, self.command
        thrust_c, rates_c = clip_command(self.cfg.vehicle, c.thrust_N, np.asarray(c.body_rates))
        self.state_log.row(STATE.row(
            t=s.t, p=s.p, v=s.v, q=s.q, w=s.w, thrust=s.thrust_N, cmd_thrust=thrust_c,
            cmd_w=rates_c, armed=self.px4.armed, main_mode=self.px4.mode.main,
            sub_mode=self.px4.mode.sub, landed=self.px4.landed))

    # -- running ----------------------------------------------------------------------------

    def run(self, stop: Callable[[], bool]) -> None:
        """Run in real time until ``stop()`` is true or the vehicle sets ``stop_reason``."""
        def should_stop() -> bool:
            return self.stop_reason is not None or stop()

        gc.collect()
        gc.freeze()  # what exists now is never collected: shorter collector pauses
        with raised_priority(PHYSICS_NICE, session_group=True) as self.priority:
            self.loop.start()
            self._unix0 = time.time()
            self.loop.run(self.step, self.on_input, [self.link.sock.sock, self.mocap_sock.sock],
                          should_stop)

    def counts(self) -> dict[str, object]:
        """Everything counted: input and its rejections, link faults, output, mocap, real time."""
        mocap = self.mocap.emulator.stats
        return {
            "input": self.link.counts.as_dict(),
            "uplink_lost": self.link.uplink.lost,
            "downlink_lost": self.link.downlink.lost,
            "messages_sent": self.link.messages_sent,
            "send_errors": self.link.sock.send_errors + self.mocap_sock.send_errors,
            "mocap": {"sent": self.mocap_sent, "dropped_random": mocap.dropped_random,
                      "dropped_scheduled": mocap.dropped_scheduled},
            "realtime": self.loop.stats.as_dict(),
            "offboard_losses_s": [round(t, 3) for t in self.px4.offboard_losses],
            "gcs_losses_s": [round(t, 3) for t in self.px4.gcs_losses],
            "vehicle_time_s": round(self.state.t, 3),
            **({"radio": self.radio.counts()} if self.radio is not None else {}),
        }

    def close(self) -> dict[str, object]:
        """Close sockets and logs; write and return the counts (``counts.json``)."""
        counts = self.counts()
        (self.log_dir / "counts.json").write_text(json.dumps(counts, indent=2) + "\n")
        self.state_log.close()
        self.tlog.close()
        self.link.sock.close()
        self.mocap_sock.close()
        return counts

