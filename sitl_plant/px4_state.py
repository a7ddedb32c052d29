"""PX4's commander as a ground station sees it: arming, flight modes, offboard, landing.

Pure logic: every call takes the vehicle time ``t`` [s]; nothing here reads a clock or touches a
socket. The flight mode is PX4's custom mode: main mode in bits 16-23 of HEARTBEAT.custom_mode,
sub mode in bits 24-31 (``px4_custom_mode.h``).

Semantics kept from PX4:

- OFFBOARD is entered only once valid setpoints have streamed at more than 2 Hz (no gap over
  0.5 s) for ``OFFBOARD_STREAM_S`` = 1 s; otherwise the request is DENIED with a STATUSTEXT.
- In OFFBOARD, no valid setpoint for ``offboard_loss_timeout_s`` (COM_OF_LOSS_T) switches to
  AUTO.LAND; the last setpoint is flown until then.
- AUTO.LAND (and, with no RC and no position controller here, any other mode in the air)
  descends; touchdown detected in AUTO.LAND disarms.
- The land detector (``MulticopterLandDetector``, as in a mode without climb-rate control: the
  rate setpoints of OFFBOARD) says landed only after ``LANDED_HOLD_S`` on the floor with the
  throttle at most ``LANDED_MAX_THROTTLE``: a vehicle held on the floor at hover thrust is not
  landed, and its disarm is DENIED unless forced.
- Disarming in the air is DENIED unless forced (param2 = 21196, PX4's kill magic:
  ``gcs_hybrid.mavlink.commands.FORCE_DISARM``).
- Data-link loss (COM_DL_LOSS_T = ``gcs_timeout_s``, with NAV_DLL_ACT = Land): once a ground
  station's HEARTBEAT (MAV_TYPE_GCS) has been heard, none for ``gcs_timeout_s`` switches an armed
  vehicle to AUTO.LAND (on the floor, the land detector then disarms it at once).
- A position estimate (EKF2 fusing forwarded mocap: ODOMETRY / VISION_POSITION_ESTIMATE) lasts
  ``position_valid_s`` (EKF2_NOAID_TOUT) after the last one: AUTO.LAND holds position with one.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.mavlink.autopilot import Px4AutoSubMode, Px4MainMode, enum_name, pymavlink_enum

#: Setpoint stream needed before OFFBOARD is accepted: longest gap [s] (> 2 Hz) and duration [s].
OFFBOARD_MAX_GAP_S = 0.5
OFFBOARD_STREAM_S = 1.0
#: How long the vehicle must rest on the floor at low throttle before the land detector says
#: landed [s]: LNDMC_TRIG_TIME, the three stages ground contact, maybe landed, landed.
LANDED_HOLD_S = 1.0
#: The highest throttle (normalised thrust 0..1) the land detector takes for landed: PX4's
#: maybe-landed stage without climb-rate control asks MPC_MANTHR_MIN (0.08) + 0.01.
LANDED_MAX_THROTTLE = 0.09
Result = pymavlink_enum("Result", mavlink, "MAV_RESULT_",
                        "ACCEPTED TEMPORARILY_REJECTED DENIED UNSUPPORTED FAILED",
                        "MAV_RESULT values used in COMMAND_ACK.")
LandedState = pymavlink_enum("LandedState", mavlink, "MAV_LANDED_STATE_",
                             "UNDEFINED ON_GROUND IN_AIR TAKEOFF LANDING",
                             "MAV_LANDED_STATE (EXTENDED_SYS_STATE.landed_state).")


class Motors(enum.Enum):
    """What drives the motors: nothing, idle on the floor, the offboard setpoint, the autoland."""

    OFF = "off"
    IDLE = "idle"
    OFFBOARD = "offboard"
    LAND = "land"


@dataclass(frozen=True)
class FlightMode:
    """A PX4 flight mode: main mode and (for AUTO) sub mode."""

    main: int
    sub: int = 0

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode: main mode in bits 16-23, sub mode in bits 24-31."""
        return (self.main << 16) | (self.sub << 24)

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> FlightMode:
        return cls((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)

    @property
    def name(self) -> str:
        main = enum_name(Px4MainMode, self.main)
        if main is None:
            return f"mode {self.main}.{self.sub}"
        if self.main != Px4MainMode.AUTO:
            return main
        return f"AUTO.{enum_name(Px4AutoSubMode, self.sub) or self.sub}"


POSCTL = FlightMode(Px4MainMode.POSCTL)
OFFBOARD = FlightMode(Px4MainMode.OFFBOARD)
AUTO_LAND = FlightMode(Px4MainMode.AUTO, Px4AutoSubMode.LAND)
AUTO_LOITER = FlightMode(Px4MainMode.AUTO, Px4AutoSubMode.LOITER)
#: Modes a ground station may switch to.
SUPPORTED_MODES = (POSCTL, OFFBOARD, AUTO_LAND, AUTO_LOITER)


@dataclass(frozen=True)
class Decision:
    """The answer to a request: a MAV_RESULT and, when the request is refused or changes
    something a pilot must know, a STATUSTEXT line."""

    result: Result
    text: str | None = None


class SetpointStream:
    """Times of valid offboard setpoints: whether they form a > 2 Hz stream of >= 1 s."""

    def __init__(self) -> None:
        self.last: float | None = None
        self._streak_start = 0.0

    def on_setpoint(self, t: float) -> None:
        if self.last is None or t - self.last > OFFBOARD_MAX_GAP_S:
            self._streak_start = t
        self.last = t

    def established(self, t: float) -> bool:
        """A setpoint within the last 0.5 s, and no longer gap for the last 1 s."""
        return (self.last is not None and t - self.last <= OFFBOARD_MAX_GAP_S
                and t - self._streak_start >= OFFBOARD_STREAM_S)

    def age(self, t: float) -> float:
        """Seconds since the last valid setpoint (infinite if none)."""
        return float("inf") if self.last is None else t - self.last


class PositionAiding:
    """Whether the vehicle has a position estimate: an external position arrived within the
    last ``valid_s`` [s] (EKF2 dead-reckons that long without aiding, then drops the position)."""

    def __init__(self, valid_s: float) -> None:
        self.valid_s = valid_s
        self.last: float | None = None

    def on_position(self, t: float) -> None:
        self.last = t

    def valid(self, t: float) -> bool:
        return self.last is not None and t - self.last <= self.valid_s


class LandDetector:
    """PX4's ``MulticopterLandDetector`` without climb-rate control: ``landed`` once the vehicle
    has rested on the floor at low throttle for ``LANDED_HOLD_S``; ``landed`` at the start: the
    state at ``t0`` [s] (True for a vehicle switched on on the floor)."""

    def __init__(self, landed: bool, t0: float) -> None:
        self.landed = landed
        self._resting_since: float | None = t0 - LANDED_HOLD_S if landed else None

    def update(self, t: float, touching_floor: bool, throttle: float) -> None:
        """At ``t`` [s]: ``touching_floor``, the vehicle rests on the floor; ``throttle``, the
        normalised thrust 0..1 the motors are commanded."""
        if touching_floor and throttle <= LANDED_MAX_THROTTLE:
            if self._resting_since is None:
                self._resting_since = t
            self.landed = t - self._resting_since >= LANDED_HOLD_S
        else:
            self._resting_since = None
            self.landed = False

    def quiet_until(self, contact_until: float) -> float:
        """Until when [s] :meth:`update` changes nothing, its inputs held until
        ``contact_until`` [s]."""
        if self._resting_since is not None and not self.landed:
            return min(contact_until, self._resting_since + LANDED_HOLD_S)
        return contact_until


class Px4State:
    """Arming, flight mode, offboard stream and loss, land detector.

    ``landed`` is the land-detector state at ``t0`` [s] (True for a vehicle switched on on the
    floor). ``gcs_timeout_s`` [s]: the data-link loss timeout (infinite: none);
    ``position_valid_s`` [s]: how long a forwarded position lasts (0: never used).
    STATUSTEXT lines raised by :meth:`update` (failsafes, auto-disarm) collect in
    :meth:`pop_texts`.
    """

    def __init__(self, offboard_loss_timeout_s: float, landed: bool, t0: float = 0.0, *,
                 gcs_timeout_s: float = math.inf, position_valid_s: float = 0.0) -> None:
        self.offboard_loss_timeout_s = offboard_loss_timeout_s
        self.gcs_timeout_s = gcs_timeout_s
        self.position = PositionAiding(position_valid_s)
        self.armed = False
        self.mode = POSCTL
        self.land_detector = LandDetector(landed, t0)
        self.setpoints = SetpointStream()
        #: Vehicle time [s] of each offboard-loss failsafe.
        self.offboard_losses: list[float] = []
        #: Vehicle time [s] of each data-link loss, and of the last GCS HEARTBEAT (None: none yet).
        self.gcs_losses: list[float] = []
        self.gcs_last: float | None = None
        self._t0 = t0
        self._gcs_lost = False
        self._texts: list[str] = []

    @property
    def landed(self) -> bool:
        """The land detector's state (:class:`LandDetector`)."""
        return self.land_detector.landed

    @property
    def mode(self) -> FlightMode:
        """The flight mode."""
        return self._mode

    @mode.setter
    def mode(self, mode: FlightMode) -> None:
        self._mode = mode
        self._offboard = mode == OFFBOARD  # asked at every physics step
        self._auto_land = mode == AUTO_LAND

    def pop_texts(self) -> list[str]:
        texts, self._texts = self._texts, []
        return texts

    def on_setpoint(self, t: float) -> None:
        """A valid SET_ATTITUDE_TARGET arrived at ``t``."""
        self.setpoints.on_setpoint(t)

    def on_gcs_heartbeat(self, t: float) -> None:
        """A ground station's HEARTBEAT arrived at ``t``."""
        self.gcs_last = t
        if self._gcs_lost:
            self._gcs_lost = False
            self._texts.append("Data link regained")

    def gcs_silence(self, t: float) -> float:
        """Seconds without a GCS HEARTBEAT at ``t``: since the last one, or since ``t0``."""
        return t - (self._t0 if self.gcs_last is None else self.gcs_last)

    def request_arm(self, t: float, arm: bool, force: bool) -> Decision:
        """MAV_CMD_COMPONENT_ARM_DISARM."""
        if arm:
            if self.armed:
                return Decision(Result.ACCEPTED)
            self.armed = True
            return Decision(Result.ACCEPTED, "Armed by external command")
        if not self.armed:
            return Decision(Result.ACCEPTED)
        if not self.landed and not force:
            return Decision(Result.DENIED, "Disarming denied: not landed")
        self.armed = False
        return Decision(Result.ACCEPTED, "Disarmed by external command")

    def request_mode(self, t: float, mode: FlightMode) -> Decision:
        """MAV_CMD_DO_SET_MODE to PX4 custom mode ``mode``."""
        if mode not in SUPPORTED_MODES:
            return Decision(Result.UNSUPPORTED, f"Mode {mode.name} is not supported")
        if mode == OFFBOARD and not self.setpoints.established(t):
            return Decision(Result.DENIED,
                            "Switching to Offboard is currently not possible: no offboard signal")
        self.mode = mode
        return Decision(Result.ACCEPTED)

    def update(self, t: float, touching_floor: bool, throttle: float) -> None:
        """Advance the commander to ``t``: land detector (its inputs: :meth:`LandDetector.update`),
        offboard loss, data-link loss, disarm on touchdown."""
        self.land_detector.update(t, touching_floor, throttle)
        # Failsafes act on an armed vehicle only: after a disarm the setpoints may stop.
        if (self.armed and self._offboard
                and self.setpoints.age(t) > self.offboard_loss_timeout_s):
            self.mode = AUTO_LAND
            self.offboard_losses.append(t)
            self._texts.append("Failsafe activated: no offboard signal, landing")
        if (self.gcs_last is not None and not self._gcs_lost
                and self.gcs_silence(t) > self.gcs_timeout_s):
            self._gcs_lost = True
            self.gcs_losses.append(t)
            self._texts.append("Connection to ground station lost")
            if self.armed and not self._auto_land:
                self.mode = AUTO_LAND
                self._texts.append("Failsafe activated: no GCS connection, landing")
        if self.armed and self.landed and self._auto_land:
            self.armed = False
            self._texts.append("Landing detected, disarmed")

    def gcs_deadline(self) -> float:
        """When [s] the data-link loss fires unless a GCS HEARTBEAT comes (infinite: it has)."""
        if self._gcs_lost:
            return math.inf
        return (self._t0 if self.gcs_last is None else self.gcs_last) + self.gcs_timeout_s

    def exit_reason(self, t: float) -> str | None:
        """Why a plant started by a ground station should end now (None: it should not): its
        ground station is gone and the vehicle is disarmed on the floor, after an offboard-loss
        failsafe or with no GCS HEARTBEAT for ``gcs_timeout_s`` (since ``t0`` if none came)."""
        if self.armed or not self.landed:
            return None
        if self.offboard_losses:
            return "landed and disarmed after offboard loss"
        if self.gcs_silence(t) > self.gcs_timeout_s:
            return (f"no ground station: no GCS HEARTBEAT for {self.gcs_timeout_s:g} s, "
                    "disarmed on the ground")
        return None

    def motors(self) -> Motors:
        """What drives the motors now."""
        if not self.armed:
            return Motors.OFF
        if self._offboard:
            return Motors.OFFBOARD
        if self.landed:
            return Motors.IDLE
        return Motors.LAND

    @property
    def landed_state(self) -> LandedState:
        if self.landed:
            return LandedState.ON_GROUND
        if self.armed and not self._offboard:
            return LandedState.LANDING
        return LandedState.IN_AIR
