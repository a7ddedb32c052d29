"""The SITL vehicle: the identified plant, PX4's commander, telemetry, mocap and link, wired
together on the real-time physics grid.

Per physics step k (vehicle time t_k = k / physics_rate_hz): the plant advances to t_k under
the command held since t_(k-1); the input that arrived by t_k is handled; the wind, the commander
(land detector, offboard and data-link loss, disarm on touchdown), mocap captures, telemetry
streams and the state CSV (:data:`gcs_hybrid.runlog.schema.STATE`; it and the tlog flushed every
100 ms of vehicle time) are updated at t_k; then the command for the next step is chosen
(:meth:`sitl_plant.vehicle_physics.VehiclePhysics.select_command`).
A setpoint takes effect at the first step after it arrived. Arrival is the kernel's time stamp (see
:mod:`sitl_plant.mavlink_io`), so when this process runs late and catches up on the physics
grid, each setpoint still acts from the step it arrived at rather than from when it was read.

The parts: :class:`~sitl_plant.vehicle_physics.VehiclePhysics` (plant and command),
:class:`~sitl_plant.vehicle_ports.VehiclePorts` (link and mocap socket),
:class:`~sitl_plant.vehicle_logs.VehicleLogs`, :class:`~sitl_plant.telemetry.StreamEncoder`
(what it streams) and :class:`~sitl_plant.input_handler.InputHandler` (what it answers).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock import wall
from gcs_hybrid.clock.clock import SIM_EPOCH_UNIX_S
from gcs_hybrid.clock.wire import Wire
from gcs_hybrid.config import Config, ConfigError
from gcs_hybrid.flight.heap import frozen_heap
from gcs_hybrid.flight.priority import raised_priority
from sitl_plant.idle_steps import IdleSteps
from sitl_plant.input_handler import InputHandler
from sitl_plant.lockstep import LockstepLoop
from sitl_plant.px4_state import Px4State
from sitl_plant.realtime import RealtimeLoop
from sitl_plant.telemetry import Snapshot, StreamEncoder, statustext
from sitl_plant.vehicle_logs import VehicleLogs
from sitl_plant.vehicle_physics import VehiclePhysics, touching
from sitl_plant.vehicle_ports import VehiclePorts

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

    ``lockstep``: the connection to its station's lockstep channel, to fly in simulated time
    (:class:`~sitl_plant.lockstep.LockstepLoop`, Unix time from ``SIM_EPOCH_UNIX_S``).
    """

    def __init__(self, cfg: Config, log_dir: Path, exit_when_gcs_gone: bool = False,
                 lockstep: Wire | None = None) -> None:
        check_sitl_config(cfg)
        self.cfg, self.log_dir = cfg, Path(log_dir)
        self.exit_when_gcs_gone = exit_when_gcs_gone
        self.physics = VehiclePhysics(cfg)
        self.px4 = Px4State(cfg.plant.offboard_loss_timeout_s,
                            landed=touching(self.physics.state),
                            gcs_timeout_s=cfg.plant.gcs_timeout_s,
                            position_valid_s=cfg.plant.position_valid_s)
        self.encoder = StreamEncoder(cfg, self.px4, 0.0, home=self.physics.state.p)
        self.handler = InputHandler(cfg, self.px4, self.encoder)
        self.simulated = lockstep is not None
        self._unix0 = SIM_EPOCH_UNIX_S if self.simulated else wall.unix_now()
        self.logs = VehicleLogs(cfg, self.log_dir, self._now)
        self.ports = VehiclePorts(cfg, self.logs.tlog, self._unix_time,
                                  lambda host_s: self.loop.to_vehicle(host_s),
                                  lambda: self.loop.host_now(), arrival_stamps=not self.simulated)
        self.link = self.ports.link
        self._read_each_step = not (self.simulated and self.link.sock.datagram)  # see step()
        self.idle = IdleSteps(self, cfg.plant.pass_idle_steps and not self._read_each_step
                              and self.ports.radio is None)
        self.loop: RealtimeLoop | LockstepLoop = (
            RealtimeLoop(cfg.plant.physics_rate_hz) if lockstep is None
            else LockstepLoop(cfg.plant.physics_rate_hz, lockstep, self.ports.lockstep_channels(),
                              first_busy=self.idle.first_busy))
        self.stop_reason: str | None = None
        self.priority = "not started"

    # -- wiring -----------------------------------------------------------------------------

    def _unix_time(self, t: float) -> float:
        return self._unix0 + t

    def _now(self) -> float:
        """Vehicle time [s]: that of the last physics step."""
        return self.physics.t

    def _snapshot(self) -> Snapshot:
        up = self.link.uplink
        return Snapshot(self.physics.state, self.physics.command, self.loop.load,
                        up.lost / up.offered if up.offered else 0.0,
                        self.link.counts.datagrams_rejected, self.physics.battery)

    def step(self, k: int) -> None:
        """Physics step k: advance to t_k and run everything due then.

        The plant is integrated only when something reads its state (the link's input, the
        land detector near the floor, AUTO.LAND's law, mocap, telemetry, the state row: see
        :class:`~sitl_plant.vehicle_physics.VehiclePhysics`); steps at which none of them is
        due cost a few checks.
        """
        t = k / self.cfg.plant.physics_rate_hz  # the grid's time, correctly rounded
        physics = self.physics
        physics.advance(t)
        self.ports.inject(t)  # plant.inject_file's datagrams due by t
        # What arrived by t (read late if need be); in lockstep over UDP only the uplink's
        # delayed ones (the station writes when ticked, read in on_input; a radio's come out
        # of it at any step).
        self.link.poll(t, self._handle, read=self._read_each_step)
        on_floor = physics.on_floor()  # the throttle (a thrust-map lookup) matters only there
        self.px4.update(t, on_floor, physics.throttle if on_floor else 1.0)
        self.idle.ran(on_floor)
        for text in self.px4.pop_texts():
            self.link.send(t, statustext(text, mavlink.MAV_SEVERITY_WARNING))
        physics.select_command(t, self.px4)
        if self.ports.mocap_due(t):
            self.ports.send_mocap(t, physics.state)
        if self.encoder.any_due(t):
            snap = self._snapshot()
            for msg in self.encoder.streams(t, snap):
                self.link.send(t, msg)
        self.link.flush(t)
        if self.ports.radio is not None:
            self.ports.radio.service()
        if self.logs.row_due(k):
            self._write_row()
        self.logs.poll()
        if self.exit_when_gcs_gone:
            self.stop_reason = self.px4.exit_reason(t)
            if self.stop_reason is not None:
                # A last HEARTBEAT (a ground station that hears the vehicle again sees the
                # disarm) and a last state row (the log ends with the state it stopped in).
                self.link.send(t, self.encoder.message("HEARTBEAT", t, self._snapshot()))
                self.link.flush(t)
                if not self.logs.row_due(k):
                    self._write_row()

    def on_input(self) -> None:
        """Datagrams are readable: handle them now (vehicle time). In simulated time, the
        station's answer to a step drives the step that follows it (the command is chosen
        again), as in PX4's lockstep and as input arriving by a step's time does in real time."""
        t = self.loop.now()
        handled = self.link.poll(t, self._handle)  # bounded (sitl_plant.mavlink_io)
        self.link.flush(t)
        self.ports.mocap_sock.receive(64)  # udpin mocap: learn the peer; its input is not used
        if handled:
            self.idle.input_handled()
            if self.simulated and t == self.physics.t:
                self.physics.select_command(t, self.px4)

    def _handle(self, t: float, msg: mavlink.MAVLink_message) -> str | None:
        response = self.handler.handle(t, msg, self._snapshot)  # built if a reply needs it
        for reply in response.replies:
            self.link.send(t, reply)
        if response.setpoint is not None:
            self.physics.setpoint = response.setpoint
        return response.reason

    def _write_row(self) -> None:
        self.logs.write_row(self.physics.state, self.physics.command, self.px4)

    # -- running ----------------------------------------------------------------------------

    def run(self, stop: Callable[[], bool]) -> None:
        """Run in real time until ``stop()`` is true or the vehicle sets ``stop_reason``."""
        def should_stop() -> bool:
            return self.stop_reason is not None or stop()

        with raised_priority(PHYSICS_NICE, session_group=True) as self.priority, frozen_heap():
            self.loop.start()
            if not self.simulated:
                self._unix0 = wall.unix_now()
            self.loop.run(self.step, self.on_input,
                          [self.link.sock.sock, self.ports.mocap_sock.sock], should_stop)

    def close(self) -> dict[str, object]:
        """Close sockets and logs; write and return the counts (``counts.json``)."""
        counts = vehicle_counts(self)
        self.logs.close(counts)
        self.ports.close()
        return counts


def vehicle_counts(vehicle: SitlVehicle) -> dict[str, object]:
    """Everything ``vehicle`` counted: input and its rejections, link faults, output, mocap, its
    loop (real or simulated time)."""
    radio = vehicle.ports.radio
    return {
        **vehicle.ports.counts(),
        "realtime": vehicle.loop.stats.as_dict(),
        "offboard_losses_s": [round(t, 3) for t in vehicle.px4.offboard_losses],
        "gcs_losses_s": [round(t, 3) for t in vehicle.px4.gcs_losses],
        "vehicle_time_s": round(vehicle.physics.state.t, 3),
        **({"radio": radio.counts()} if radio is not None else {}),
    }


def describe(vehicle: SitlVehicle) -> list[str]:
    """Where ``vehicle`` talks and logs, and on which clock, one line each."""
    cfg = vehicle.cfg
    return [f"MAVLink {vehicle.link.sock.describe()}, system {cfg.plant.system_id}",
            f"mocap ATT_POS_MOCAP {cfg.mocap.rate_hz:g} Hz, frame {cfg.mocap.output_frame}: "
            f"{vehicle.ports.mocap_sock.describe()}",
            f"log dir {vehicle.log_dir}",
            f"physics {cfg.plant.physics_rate_hz:g} Hz "
            + ("in simulated time, in lockstep with the ground station" if vehicle.simulated
               else "real time, asking for a raised scheduling priority")]
