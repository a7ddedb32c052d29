"""What the vehicle does with what a ground station sends, as PX4 does: COMMAND_LONG /
COMMAND_INT, SET_ATTITUDE_TARGET, TIMESYNC, PING, HEARTBEAT, forwarded mocap (ODOMETRY /
VISION_POSITION_ESTIMATE), and its parameters (PARAM_SET, PARAM_REQUEST_READ:
:mod:`sitl_plant.params`).

Pure: every method takes the vehicle time ``t`` [s] (TIMESYNC.tc1 is t in ns) and returns the
replies to send; nothing here reads a clock or a socket.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import Config
from gcs_hybrid.mavlink.commands import FORCE_DISARM
from sitl_plant.commands import RejectedInputError, Setpoint, setpoint_from_attitude_target
from sitl_plant.params import handle_param
from sitl_plant.px4_state import Decision, FlightMode, Px4State, Result
from sitl_plant.telemetry import Snapshot, StreamEncoder, statustext


@dataclass
class Response:
    """The outcome of one incoming message: ``reason`` None if acted on (else the counter key of
    why it was ignored), the replies, and a new valid setpoint if it was one."""

    reason: str | None = None
    replies: list[mavlink.MAVLink_message] = field(default_factory=list)
    setpoint: Setpoint | None = None


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _optional(param: float) -> int:
    """A COMMAND_LONG parameter a sender may leave unset (NaN, as MAVSDK does): 0 if so."""
    return round(param) if math.isfinite(param) else 0


class InputHandler:
    """PX4's answers over :class:`Px4State` for the vehicle ``cfg.vehicle``; what it sends on
    request and which streams it changes are ``encoder``'s."""

    def __init__(self, cfg: Config, px4: Px4State, encoder: StreamEncoder) -> None:
        self.cfg = cfg
        self.px4 = px4
        self.system_id = cfg.plant.system_id
        self.encoder = encoder

    def _for_us(self, target_system: int) -> bool:
        return target_system in (0, self.system_id)

    def handle(self, t: float, msg: mavlink.MAVLink_message,
               snap: Snapshot | Callable[[], Snapshot]) -> Response:
        """Answer one decoded message received at ``t``; ``snap`` describes the vehicle for a
        reply that reports it (or gives that description when called: only such a reply
        needs it)."""
        kind = msg.get_type()
        if kind == "SET_ATTITUDE_TARGET":
            try:
                sp = setpoint_from_attitude_target(
                    self.cfg.vehicle, self.system_id, msg.target_system, msg.type_mask,
                    (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate), msg.thrust)
            except RejectedInputError as exc:
                return Response(exc.reason)
            self.px4.on_setpoint(t)
            return Response(setpoint=sp)
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if not self._for_us(msg.target_system):
                return Response("other_target")
            return self._command(t, msg, snap)
        if kind == "TIMESYNC":
            if msg.tc1 == 0:  # a request: answer with our time, echoing theirs
                return Response(replies=[mavlink.MAVLink_timesync_message(
                    round(t * 1e9), msg.ts1)])
            return Response()
        if kind == "PING":
            if msg.target_system == 0:  # a request: echo it back to the sender
                return Response(replies=[mavlink.MAVLink_ping_message(
                    msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent())])
            return Response() if self._for_us(msg.target_system) else Response("other_target")
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS:
                self.px4.on_gcs_heartbeat(t)
            return Response()
        if kind in ("ODOMETRY", "VISION_POSITION_ESTIMATE"):
            return self._position(t, msg)
        if kind in ("PARAM_SET", "PARAM_REQUEST_READ"):
            if not self._for_us(msg.target_system):
                return Response("other_target")
            reason, replies = handle_param(self.px4, msg)
            return Response(reason, replies)
        return Response("unsupported_message")

    def _position(self, t: float, msg: mavlink.MAVLink_message) -> Response:
        """Forwarded mocap, as EKF2 fuses it: ODOMETRY in a local NED / FRD frame (position and
        quaternion) or VISION_POSITION_ESTIMATE (position and Euler angles), all finite."""
        if msg.get_type() == "ODOMETRY":
            if msg.frame_id not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_FRD):
                return Response("unsupported_frame")
            values = (msg.x, msg.y, msg.z, *msg.q)
        else:
            values = (msg.x, msg.y, msg.z, msg.roll, msg.pitch, msg.yaw)
        if not _finite(*values):
            return Response("non_finite")
        self.px4.position.on_position(t)
        return Response()

    def _command(self, t: float, msg: mavlink.MAVLink_message,
                 snap: Snapshot | Callable[[], Snapshot]) -> Response:
        cmd = msg.command
        params = (msg.param1, msg.param2, msg.param3, msg.param4)  # unused ones may be NaN

        def ack(result: int, reason: str | None = None, extra: list | None = None,
                text: str | None = None) -> Response:
            replies = [mavlink.MAVLink_command_ack_message(
                cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())]
            if text is not None:
                severity = (mavlink.MAV_SEVERITY_INFO if result == Result.ACCEPTED
                            else mavlink.MAV_SEVERITY_CRITICAL)
                replies.append(statustext(text, severity))
            return Response(reason, replies + (extra or []))

        def decided(d: Decision) -> Response:
            return ack(int(d.result), text=d.text)

        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if params[0] not in (0.0, 1.0):
                return ack(mavlink.MAV_RESULT_DENIED, "non_finite")
            return decided(self.px4.request_arm(t, params[0] == 1.0,
                                                _optional(params[1]) == FORCE_DISARM))
        if cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if not _finite(params[0], params[1]):
                return ack(mavlink.MAV_RESULT_DENIED, "non_finite")
            if not int(params[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return ack(mavlink.MAV_RESULT_UNSUPPORTED, "unsupported_command",
                           text="DO_SET_MODE: only PX4 custom modes are supported")
            mode = FlightMode(int(params[1]), _optional(params[2]))
            return decided(self.px4.request_mode(t, mode))
        if cmd in (mavlink.MAV_CMD_REQUEST_MESSAGE,
                   mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            msg_id = (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
                      if cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES else params[0])
            if not _finite(msg_id):
                return ack(mavlink.MAV_RESULT_DENIED, "non_finite")
            name = self.encoder.requestable(int(msg_id))
            if name is None:
                return ack(mavlink.MAV_RESULT_UNSUPPORTED, "unsupported_command")
            if callable(snap):
                snap = snap()
            return ack(mavlink.MAV_RESULT_ACCEPTED, extra=[self.encoder.message(name, t, snap)])
        if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not _finite(params[0], params[1]):
                return ack(mavlink.MAV_RESULT_DENIED, "non_finite")
            if not self.encoder.set_interval(int(params[0]), params[1], t):
                return ack(mavlink.MAV_RESULT_UNSUPPORTED, "unsupported_command")
            return ack(mavlink.MAV_RESULT_ACCEPTED)
        return ack(mavlink.MAV_RESULT_UNSUPPORTED, "unsupported_command")
