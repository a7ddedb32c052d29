"""K-saturation functions (Definition 1): smooth, strictly increasing, sigma(0) = 0,
s sigma(s) > 0 for s != 0, sigma(s) -> +-K as s -> +-inf. Elementwise on arrays (this is the
Sigma_K of vectors) and on :class:`~gcs_hybrid.control.autodiff.Jet` values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gcs_hybrid.control.autodiff import fn


@dataclass(frozen=True)
class AtanSaturation:
    """sigma_K(s) = (2K/pi) atan(s), the paper's choice (Section 7)."""

    K: float = 1.0
    name: ClassVar[str] = "atan"

    def __call__(self, s: Any) -> Any:
        return (2.0 * self.K / math.pi) * fn(np.arctan, s)

    def deriv(self, s: Any) -> Any:
        """sigma_K'(s) = (2K/pi) / (1 + s^2)."""
        return (2.0 * self.K / math.pi) / (1.0 + s * s)

    def integral(self, s: Any) -> Any:
        """int_0^s sigma_K = (2K/pi) (s atan s - 1/2 ln(1 + s^2))."""
        return (2.0 * self.K / math.pi) * (s * fn(np.arctan, s) - 0.5 * fn(np.log, 1.0 + s * s))

    def inverse_integral(self, y: np.ndarray) -> np.ndarray:
        """int_0^|y| sigma_K^-1 = -(2K/pi) ln cos(pi |y| / (2K)) for |y| < K (eq. 60)."""
        return -(2.0 * self.K / math.pi) * np.log(np.cos(math.pi * np.abs(y) / (2.0 * self.K)))


@dataclass(frozen=True)
class TanhSaturation:
    """sigma_K(s) = K tanh(s / K) (unit slope at 0)."""

    K: float = 1.0
    name: ClassVar[str] = "tanh"

    def __call__(self, s: Any) -> Any:
        return self.K * fn(np.tanh, s / self.K)

    def deriv(self, s: Any) -> Any:
        """sigma_K'(s) = 1 - tanh(s / K)^2."""
        t = fn(np.tanh, s / self.K)
        return 1.0 - t * t

    def integral(self, s: Any) -> Any:
        """int_0^s sigma_K = K^2 ln cosh(s / K), written overflow-free."""
        x = np.abs(np.asarray(s, dtype=float)) / self.K
        return self.K ** 2 * (x + np.log1p(np.exp(-2.0 * x)) - math.log(2.0))

    def inverse_integral(self, y: np.ndarray) -> np.ndarray:
        """int_0^|y| sigma_K^-1 with sigma_K^-1(u) = K artanh(u / K), for |y| < K."""
        u = np.abs(y) / self.K
        return self.K ** 2 * (u * np.arctanh(u) + 0.5 * np.log1p(-u * u))


Saturation = AtanSaturation | TanhSaturation


def make_saturation(name: str, K: float) -> Saturation:
    """The K-saturation named in config (``gains.saturation``)."""
    return {"atan": AtanSaturation, "tanh": TanhSaturation}[name](K)
