"""PX4's parameters as a ground station sees them, for the few the SITL vehicle has: PARAM_SET and
PARAM_REQUEST_READ (by name) answered with PARAM_VALUE, as PX4 does.

Only COM_OF_LOSS_T is here (the offboard-loss timeout [s], :class:`Px4State`'s
``offboard_loss_timeout_s``, from ``plant.offboard_loss_timeout_s`` at start): the ground
station sets it before arming. Any other name is ignored (``unknown_param``), as PX4 ignores a
parameter it does not have; a value outside PX4's range (0..60 s) or not REAL32 is refused
(``out_of_range``), the value unchanged.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from sitl_plant.px4_state import Px4State

COM_OF_LOSS_T = "COM_OF_LOSS_T"
#: PX4's range of COM_OF_LOSS_T [s].
COM_OF_LOSS_T_MAX_S = 60.0


def _param_id(raw: str | bytes) -> str:
    text = raw if isinstance(raw, str) else raw.decode(errors="replace")
    return text.rstrip("\x00")


def param_value(px4: Px4State) -> mavlink.MAVLink_param_value_message:
    """PARAM_VALUE of COM_OF_LOSS_T (the one parameter: index 0 of 1)."""
    return mavlink.MAVLink_param_value_message(
        COM_OF_LOSS_T.encode(), px4.offboard_loss_timeout_s, mavlink.MAV_PARAM_TYPE_REAL32, 1, 0)


def handle_param(px4: Px4State, msg: mavlink.MAVLink_message
                 ) -> tuple[str | None, list[mavlink.MAVLink_message]]:
    """(Why ignored, None if taken; the replies) of a PARAM_SET or PARAM_REQUEST_READ."""
    if _param_id(msg.param_id) != COM_OF_LOSS_T:
        return "unknown_param", []
    if msg.get_type() == "PARAM_SET":
        value = float(msg.param_value)
        if (msg.param_type != mavlink.MAV_PARAM_TYPE_REAL32 or not math.isfinite(value)
                or not 0.0 <= value <= COM_OF_LOSS_T_MAX_S):
            return "out_of_range", [param_value(px4)]
        px4.offboard_loss_timeout_s = value
    return None, [param_value(px4)]
