"""Setpoint echo plugin: the setpoints the ground station sent, and the vehicle's ATTITUDE_TARGET
compared with them: its body rates, PX4's ``vehicle_rates_setpoint``, which in OFFBOARD with
body rates is the last SET_ATTITUDE_TARGET received, from whichever sender. Its thrust is not
compared: PX4 reports the thrust of its attitude setpoint there, which OFFBOARD with body rates
does not update (a sender that copies the station's rates and changes only the thrust is not
seen), and the SITL vehicle is judged as PX4 is. ArduPilot's ATTITUDE_TARGET is its attitude
controller's shaped target, no echo: it is not compared (:func:`echoes`).

While ``watching`` (the flight's setpoints fly the vehicle), an echo that matches none of the
setpoints sent over the last :data:`ECHO_WINDOW_S` is *foreign*: the vehicle flies something
the station did not send (another sender's setpoint, or its own controller's: disarmed, in
another mode). It is kept (``foreign_t``, ``foreign``) for the failsafes
(:mod:`gcs_hybrid.flight.taken`), reported to ``on_foreign``, and a HEARTBEAT is asked for at
once (MAV_CMD_REQUEST_MESSAGE): what it says (disarmed? which mode?) tells which it is within
a round trip, not at the next 1 Hz one; ``answered`` says that a HEARTBEAT of the vehicle came
after the last foreign echo (subscribed after the telemetry, so its state is that HEARTBEAT's
by then). A match is within :data:`RATE_TOLERANCE_RAD_S` on each rate (the echo has been
through float32; the setpoints sent were clamped to ``vehicle.max_rate_deg_s``, the vehicle's
own limits). A vehicle that streams no ATTITUDE_TARGET is not compared: PX4 streams it in
OFFBOARD with body rates from 0.5 s after its last attitude setpoint (releases before that
change send none there), at its stream's rate (10 Hz on an onboard link, the SITL vehicle's),
which bounds how soon another sender is seen; summary.json's ``setpoint_echoes`` counts the
echoes compared.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

if TYPE_CHECKING:  # annotations only
    from gcs_hybrid.mavlink.link import MavlinkLink

#: How far back [s] a setpoint sent may be what the vehicle echoes: the vehicle holds the last
#: one it received for its offboard-loss timeout (PX4's COM_OF_LOSS_T: 1 s by default), and its
#: echo comes a round trip later (link.max_rtt_s: 0.5 s).
ECHO_WINDOW_S = 2.0
#: The largest difference of a matching echo's body rate [rad/s].
RATE_TOLERANCE_RAD_S = 1e-3


def echoes(autopilot: str) -> bool:
    """Whether ``link.autopilot``'s ATTITUDE_TARGET echoes the body rates it was sent."""
    return autopilot == "px4"


def matches(rates: np.ndarray, sent_rates: np.ndarray) -> bool:
    """Whether the echo's body ``rates`` [rad/s] are those of that setpoint."""
    return bool(np.all(np.abs(rates - sent_rates) <= RATE_TOLERANCE_RAD_S))


class SetpointEcho:
    """Subscribes to ATTITUDE_TARGET and HEARTBEAT on ``link`` (after the telemetry);
    :meth:`sent` records each setpoint sent. Times are the link's clock [s]."""

    def __init__(self, link: MavlinkLink, on_foreign: Callable[[str], None] | None = None) -> None:
        self.link = link
        self._on_foreign = on_foreign or (lambda text: None)
        self._sent: deque[tuple[float, np.ndarray]] = deque()
        self.watching = False  #: compare the echoes (the flight sets it)
        self.echoes = 0  #: ATTITUDE_TARGETs compared
        self.foreign_t: float | None = None  #: when the last foreign echo came
        self.foreign = ""  #: what it showed
        self.answered = False  #: a vehicle HEARTBEAT came since the last foreign echo
        link.subscribe("ATTITUDE_TARGET", self._echo)
        link.subscribe("HEARTBEAT", self._heartbeat)

    def sent(self, rates: np.ndarray) -> None:
        """A setpoint went out now, of body ``rates`` [rad/s, FRD]."""
        now = self.link.clock()
        self._sent.append((now, np.array(rates, dtype=float)))
        while self._sent and self._sent[0][0] < now - ECHO_WINDOW_S:
            self._sent.popleft()

    def _heartbeat(self, msg: Any) -> None:
        if msg.type != mavlink.MAV_TYPE_GCS:
            self.answered = True

    def _echo(self, msg: Any) -> str | None:
        values = [msg.thrust, msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate]
        if not np.all(np.isfinite(values)):
            return "non_finite"
        if not self.watching or not self._sent:
            return None
        self.echoes += 1
        rates = np.array(values[1:])
        now = self.link.clock()
        if any(t >= now - ECHO_WINDOW_S and matches(rates, sent)
               for t, sent in reversed(self._sent)):
            return None
        self.foreign_t, self.answered = now, False
        self.foreign = f"rates {np.round(rates, 3)} rad/s, thrust {values[0]:.3f}"
        self._on_foreign(self.foreign)
        cfg = self.link.cfg
        self.link.send(self.link.mav.command_long_encode(
            cfg.target_system, cfg.target_component, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
            mavlink.MAVLINK_MSG_ID_HEARTBEAT, 0, 0, 0, 0, 0, 0))
        return None
