"""The poses in one wake-up's MAVLink mocap datagrams (no I/O: the datagrams and the clock's
arrival times are given): ATT_POS_MOCAP and ODOMETRY, MAVLink 2 or 1, through the
:class:`~gcs_hybrid.mocap.pipeline.PosePipeline` (conversion, gate, counters).

Bounded work per wake-up: up to :data:`DATAGRAMS_PER_WAKEUP` datagrams of the configured sender
are all decoded, gated and yielded in the order they arrived (their capture order: the flight
fuses them so); of a deeper backlog (a ground station that was stalled, or fell behind) only the
newest, the older ones dropped undecoded, each counted as rejected (``backlog``). The newest
rather than the oldest because the flight needs the pose now: frames as old as a backlog, fused
one by one behind it, hold the estimate that far behind, and a station slow enough to fall
behind falls further behind the more it takes at a time; the newest frame, and those that follow
it, give the filter its position and velocity at once.

Each pose's receive time is its datagram's arrival (the kernel's stamp, put on the flight's
clock by :class:`~gcs_hybrid.clock.arrival.Arrivals`), not when it was read, so a frame read late
is judged by when it came: a ground station's own stall is not the mocap's latency.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Callable, Sequence

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock.arrival import Arrivals, Datagram
from gcs_hybrid.config import MocapInputConfig
from gcs_hybrid.mavlink.frames import FrameReader
from gcs_hybrid.mocap.pipeline import PoseFrame, PosePipeline

#: Maps a vehicle time [s] to the ground station's clock [s]; None while no mapping is known.
VehicleToLocal = Callable[[float], float | None]

#: The most datagrams of the sender decoded at a wake-up (one when the station keeps up); with
#: more waiting, the newest only. Measured on a station that spends 9 ms on each datagram it
#: decodes, after a 0.1-0.45 s stall (tests/test_mocap_stall.py): decoding the newest 8 of a
#: backlog, it caught up with the 100 Hz stream only 0.6 s later, its estimate up to 8 mm off
#: meanwhile, and after a 450 ms stall its pose was 0.51 s old once it had them (a timeout);
#: decoding the newest only, it is back at once, its estimate no worse than before the stall.
DATAGRAMS_PER_WAKEUP = 3
#: ODOMETRY frames accepted: the pose of a body FRD frame in a local NED or FRD frame.
ODOMETRY_FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_FRD)
ODOMETRY_CHILD_FRAMES = (mavlink.MAV_FRAME_BODY_FRD,)


class MavlinkPoses:
    """The accepted poses of the datagrams of one wake-up after another (see the module).

    Time stamps (``time_usec``): with ``cfg.time_base == "vehicle"`` the capture time is
    ``vehicle_to_local(time_usec * 1e-6)``; when that is None (no callable, or no mapping yet) it
    falls back to receive - ``cfg.latency_s`` (counted in ``time_fallbacks``). With
    ``"receive"`` it is receive - ``cfg.latency_s`` and ``time_usec`` is ignored. The gate checks
    repeats, order and speed on ``time_usec`` (vehicle) or on that capture time (receive).
    ``cfg.frame`` applies to both messages; ODOMETRY must declare ``frame_id`` LOCAL_NED or
    LOCAL_FRD and ``child_frame_id`` BODY_FRD (else ``odometry_frame``), and quality -1 (failed)
    is ``odometry_failed``. Other messages are ``other_message``.

    Only the configured sender is heard: a datagram from an address not in ``cfg.source_hosts``
    is ``other_source`` (dropped undecoded), a message from a system id other than
    ``system_id`` is ``other_system``.
    """

    def __init__(self, cfg: MocapInputConfig, system_id: int,
                 vehicle_to_local: VehicleToLocal | None = None) -> None:
        self.cfg, self.system_id = cfg, system_id
        self._hosts = frozenset(str(ipaddress.ip_address(h)) for h in cfg.source_hosts)
        self._vehicle_to_local = vehicle_to_local
        self.pipeline = PosePipeline(cfg)
        #: Reads every datagram (unsigned, any system: it keeps no state between datagrams).
        self._reader = FrameReader()
        #: Bytes of every datagram read (from any sender): the lockstep's ``mocap`` channel.
        self.bytes_in = 0

    def read(self, datagrams: Sequence[Datagram], arrivals: Arrivals) -> list[PoseFrame]:
        """The frames accepted from ``datagrams`` (oldest first, as read at one wake-up), each
        received when its datagram arrived (``arrivals``)."""
        ours = []
        for d in datagrams:
            self.bytes_in += len(d.data)
            if d.addr[0] in self._hosts:
                ours.append(d)
            else:
                self.pipeline.reject("other_source")
        if len(ours) > DATAGRAMS_PER_WAKEUP:  # a backlog: the newest only
            self.pipeline.reject("backlog", len(ours) - 1)
            ours = ours[-1:]
        frames = []
        for d in ours:
            t_receive = arrivals.at(d.stamp)
            datagram = self._reader.feed(d.data, datagram=True)
            if datagram.bad_reason is not None:
                self.pipeline.reject(datagram.bad_reason)
            for msg in datagram.messages:
                frame = self._handle(msg, t_receive)
                if frame is not None:
                    frames.append(frame)
        return frames

    def _handle(self, msg: mavlink.MAVLink_message, t_receive: float) -> PoseFrame | None:
        if msg.get_srcSystem() != self.system_id:
            self.pipeline.reject("other_system")
            return None
        msg_id = msg.get_msgId()
        if msg_id == mavlink.MAVLINK_MSG_ID_ODOMETRY:
            if msg.frame_id not in ODOMETRY_FRAMES or msg.child_frame_id not in (
                    ODOMETRY_CHILD_FRAMES):
                self.pipeline.reject("odometry_frame")
                return None
            if msg.quality == -1:
                self.pipeline.reject("odometry_failed")
                return None
        elif msg_id != mavlink.MAVLINK_MSG_ID_ATT_POS_MOCAP:
            self.pipeline.reject("other_message")
            return None
        t_fallback = t_receive - self.cfg.latency_s
        if self.cfg.time_base == "receive":
            stamp, t_capture, fallback = t_fallback, t_fallback, False
        else:
            stamp = msg.time_usec * 1e-6
            mapped = None if self._vehicle_to_local is None else self._vehicle_to_local(stamp)
            fallback = mapped is None
            t_capture = t_fallback if mapped is None else mapped
        return self.pipeline.process(stamp, t_capture, t_receive,
                                     np.array([msg.x, msg.y, msg.z]), np.array(msg.q),
                                     time_fallback=fallback)
