"""Wind: a constant velocity plus gusts, and the acceleration it gives the vehicle.

Gusts are a first-order Gauss-Markov (Ornstein-Uhlenbeck) process per NED axis, stationary with
standard deviation ``gust_m_s`` and correlation time ``gust_time_constant_s``, sampled exactly at
the times asked for (increasing). Pure: time is an argument; the only state is the process value
and its random generator (seeded from the config).
"""

from __future__ import annotations

import math

import numpy as np

from gcs_hybrid.config import WindConfig


class Wind:
    """Wind velocity w(t) [m/s, NED] and the push ``drag_per_mass_1_s * w(t)`` [m/s^2]."""

    def __init__(self, cfg: WindConfig, t0: float = 0.0) -> None:
        self.cfg = cfg
        self._rng = np.random.default_rng(cfg.seed)
        self._mean = np.array(cfg.velocity_m_s, dtype=float)
        self._gust = cfg.gust_m_s * self._rng.standard_normal(3)
        self._t = float(t0)

    def velocity(self, t: float) -> np.ndarray:
        """w(t) [m/s, NED]; ``t`` must not be earlier than the previous call's."""
        if t < self._t:
            raise ValueError(f"t: {t!r} s is earlier than the wind's time {self._t!r} s")
        if self.cfg.gust_m_s > 0 and t > self._t:
            a = math.exp(-(t - self._t) / self.cfg.gust_time_constant_s)
            self._gust = (a * self._gust + self.cfg.gust_m_s * math.sqrt(1.0 - a * a)
                          * self._rng.standard_normal(3))
        self._t = float(t)
        return self._mean + self._gust

    def acceleration(self, t: float) -> np.ndarray:
        """The wind's acceleration of the vehicle at ``t`` [m/s^2, NED]."""
        return self.cfg.drag_per_mass_1_s * self.velocity(t)
