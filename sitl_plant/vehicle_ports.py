"""What the vehicle talks on: its MAVLink link (UDP, or the emulated serial radio; signed if
``plant.signing_key_file`` is set) and the mocap system's ATT_POS_MOCAP datagrams."""

from __future__ import annotations

from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import Config
from gcs_hybrid.mavlink.frames import encode_frame
from gcs_hybrid.mavlink.signing import SigningKeyError, read_signing_key
from gcs_hybrid.runlog.tlog import TlogWriter
from gcs_hybrid.sim.dynamics import PlantState
from sitl_plant.injection import Injection
from sitl_plant.lockstep import Channels
from sitl_plant.mavlink_io import UdpSocket, VehicleLink
from sitl_plant.mocap_stream import MocapStream, att_pos_mocap, output_conversion
from sitl_plant.serial_port import SerialPort, open_transport


class VehiclePorts:
    """The link (its frames logged to ``tlog``) and the mocap socket, open.

    ``unix_time(t)`` maps vehicle time [s] to Unix time (signing time stamps); ``host_now()``
    is the clock arrivals are stamped on and ``vehicle_time(host_s)`` maps such a stamp to
    vehicle time; ``arrival_stamps``: the kernel's stamps on UDP input (real time only).
    """

    def __init__(self, cfg: Config, tlog: TlogWriter, unix_time: Callable[[float], float],
                 vehicle_time: Callable[[float], float], host_now: Callable[[], float],
                 arrival_stamps: bool = True) -> None:
        try:
            key = (read_signing_key(cfg.plant.signing_key_file) if cfg.plant.signing_key_file
                   else None)
        except SigningKeyError as exc:
            raise SigningKeyError(f"plant.signing_key_file: {exc}") from None
        transport = open_transport(cfg.plant, host_now, arrival_stamps)
        #: The emulated radio when the link is serial (its downlink is released every step).
        self.radio = transport if isinstance(transport, SerialPort) else None
        self.link = VehicleLink(transport, cfg.plant.system_id, cfg.plant.link, tlog,
                                unix_time, signing_key=key, vehicle_time=vehicle_time)
        self.mocap = MocapStream(cfg.mocap, 0.0)
        self._mocap_frame = output_conversion(cfg.mocap.output_frame)
        self.mocap_sock = UdpSocket(cfg.plant.mocap_endpoint(), arrival_stamps)
        self.mocap_mav = mavlink.MAVLink(None, srcSystem=cfg.plant.system_id,
                                         srcComponent=mavlink.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY)
        self.mocap_sent = 0
        self.injection = Injection(cfg.plant.inject_file)

    def mocap_due(self, t: float) -> bool:
        """Whether the mocap captures or sends anything at the step at ``t`` [s]."""
        return self.mocap.busy(t)

    def inject(self, t: float) -> None:
        """The datagrams of ``plant.inject_file`` due by vehicle time ``t`` [s]: sent to the
        ground station's link or mocap port, or taken into the vehicle's own input."""
        for item in self.injection.due(t):
            if item.to == "link":
                self.link.sock.send(item.data)
            elif item.to == "mocap":
                self.mocap_sock.send(item.data)
            else:
                self.link.uplink.offer(t, item.data)

    def send_mocap(self, t: float, state: PlantState) -> None:
        """The mocap captures of ``state`` due by vehicle time ``t`` [s], sent (steps at which
        :meth:`mocap_due` is False may skip this)."""
        self.mocap.on_step(state)
        for frame in self.mocap.due(t):
            msg = att_pos_mocap(frame, self._mocap_frame)
            self.mocap_sock.send(encode_frame(self.mocap_mav, msg, 0.0))  # never signed
            self.mocap_sent += 1

    def lockstep_channels(self) -> Channels:
        """The byte counters of what goes to the ground station and comes from it."""
        sock = self.link.sock
        return Channels(out={"link": lambda: sock.bytes_sent,
                             "mocap": lambda: self.mocap_sock.bytes_sent},
                        in_={"link": lambda: sock.bytes_received})

    def counts(self) -> dict[str, object]:
        """Input and its rejections, link faults, output and mocap, counted."""
        mocap = self.mocap.emulator.stats
        return {
            "input": self.link.counts.as_dict(),
            "uplink_lost": self.link.uplink.lost,
            "downlink_lost": self.link.downlink.lost,
            "messages_sent": self.link.messages_sent,
            "send_errors": self.link.sock.send_errors + self.mocap_sock.send_errors,
            "mocap": {"sent": self.mocap_sent, "dropped_random": mocap.dropped_random,
                      "dropped_scheduled": mocap.dropped_scheduled},
            "injected": dict(self.injection.injected),
        }

    def close(self) -> None:
        self.link.sock.close()
        self.mocap_sock.close()
