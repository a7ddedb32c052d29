"""The reference as flown: set at the takeoff (its time 0), switched to a controlled landing
from where the vehicle is when a failsafe or the operator asks for one."""

from __future__ import annotations

import math

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.reference.trajectory import (
    Hover,
    Landing,
    Reference,
    ReferenceSample,
    reference_from_config,
)


class Course:
    """The flight's reference, the run time [s] of its start (``t_takeoff``, None before it) and
    the end of its landing [s, reference time]."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.ref: Reference | None = None
        self.t_takeoff: float | None = None
        self.landing_end = math.inf

    def start(self, t: float, start_position: np.ndarray | None) -> None:
        """Take off at run time ``t`` [s] from ``start_position`` [m, NED] (the first frame's)."""
        tr = self.cfg.trajectory
        self.ref = reference_from_config(self.cfg, start_position=start_position)
        self.landing_end = tr.land_at_s + tr.landing_s
        self.t_takeoff = t

    def t_ref(self, t: float) -> float:
        """The reference's time [s] at run time ``t``: 0 at the takeoff start."""
        return t - self.t_takeoff

    def at(self, t: float) -> ReferenceSample:
        """The reference at run time ``t`` [s]."""
        return self.ref(self.t_ref(t))

    def land_here(self, t: float, position: np.ndarray | None) -> None:
        """From run time ``t`` [s]: a C4 descent from ``position`` [m, NED] (None: where the
        reference is), keeping the reference's yaw."""
        t = self.t_ref(t)
        p = position if position is not None else self.ref(t).p
        R = self.ref(t).R
        hold = Hover((float(p[0]), float(p[1]), float(p[2])), yaw=math.atan2(R[1, 0], R[0, 0]))
        self.ref = Landing(hold, start_s=t, duration=self.cfg.trajectory.landing_s,
                           floor_z_m=self.cfg.flight.floor_z_m)
        self.landing_end = t + self.cfg.trajectory.landing_s
