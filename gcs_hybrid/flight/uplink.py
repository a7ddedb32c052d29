"""What the flight sends the vehicle besides commands: rate setpoints, idle setpoints streamed
while a command is awaited, and the mocap pose forwarded to its estimator."""

from __future__ import annotations

import numpy as np

from gcs_hybrid.estimation.kalman import KalmanState
from gcs_hybrid.flight.context import Context
from gcs_hybrid.mavlink.echo import SetpointEcho
from gcs_hybrid.mavlink.link import MavlinkLink
from gcs_hybrid.mavlink.setpoints import TYPE_MASK_RATES_THRUST, RateSetpoint, rate_setpoint
from gcs_hybrid.mocap.forward import odometry, vision_position_estimate
from gcs_hybrid.mocap.pipeline import PoseFrame


class Uplink:
    """Setpoints and forwarded poses on ``link``, stamped with the run time; each setpoint sent
    is recorded in ``echo`` (None: not compared)."""

    def __init__(self, ctx: Context, link: MavlinkLink, echo: SetpointEcho | None = None) -> None:
        self.ctx, self.link, self.echo = ctx, link, echo

    def setpoint(self, thrust_N: float, rates: np.ndarray) -> RateSetpoint:
        """Send SET_ATTITUDE_TARGET: thrust [N] and body rates [rad/s, FRD], clamped."""
        cfg = self.ctx.cfg
        sp = rate_setpoint(cfg.vehicle, thrust_N, rates)
        boot_ms = int(self.ctx.t() * 1000) & 0xFFFFFFFF
        self.link.send(self.link.mav.set_attitude_target_encode(
            boot_ms, cfg.link.target_system, cfg.link.target_component, TYPE_MASK_RATES_THRUST,
            [1.0, 0.0, 0.0, 0.0], *sp.body_rates.tolist(), sp.thrust))
        if self.echo is not None:
            self.echo.sent(sp.body_rates)
        return sp

    def idle(self) -> None:
        """One setpoint with the motors idle."""
        self.setpoint(0.0, np.zeros(3))

    async def stream_idle(self) -> None:
        """Idle setpoints at the control rate until cancelled."""
        period = 1.0 / self.ctx.cfg.controller.rate_hz
        while True:
            self.idle()
            await self.ctx.clock.sleep(period)

    def forward(self, frame: PoseFrame, kf: KalmanState, w: np.ndarray) -> None:
        """The pose to the vehicle's estimator (``link.forward_mocap``), if configured."""
        mode = self.ctx.cfg.link.forward_mocap
        if mode == "none":
            return
        usec = int(self.ctx.t(frame.t_capture) * 1e6)
        if mode == "odometry":
            msg = odometry(self.link.mav, usec, frame.position, frame.rotation, kf.velocity, w)
        else:
            msg = vision_position_estimate(self.link.mav, usec, frame.position, frame.rotation)
        self.link.send(msg)
