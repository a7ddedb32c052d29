"""One flight of a baseline behind the hybrid controller's interface: ``update(t, p, v, R, w,
ref) -> Command``, ``state`` (a :class:`.ControllerState`: eta1 about the law's desired
attitude, NaN for the hybrid-only h, z, b1, b2, lyapunov) and ``last``. It is the batched law
on a batch of one, so a batch's flight i is this controller's flight, exactly."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs_hybrid.control.baselines.batch import BatchBaseline
from gcs_hybrid.control.controller import Command, ControllerState, checked_inputs
from gcs_hybrid.reference.trajectory import ReferenceSample

_NAN3 = np.full(3, np.nan)
_NAN9 = np.full(9, np.nan)


@dataclass(frozen=True)
class BaselineStep:
    """The last update of a baseline: its command; a baseline's h never jumps."""

    command: Command
    jumped: bool = False


class BaselineController:
    """A baseline law (one of :mod:`gcs_hybrid.control.baselines`) for one flight: ``state``
    (the logged controller state: NaN where the hybrid law's has no counterpart) and ``last``
    (the last step, or None) as :class:`HybridController` has them."""

    def __init__(self, batch: BatchBaseline) -> None:
        self._batch = batch
        self.state = ControllerState(h=math.nan, z=_NAN3, b1=_NAN3, b2=_NAN3)
        self.last: BaselineStep | None = None

    def update(self, t: float, p: Any, v: Any, R: Any, w: Any, ref: Any) -> Command:
        """The command for time ``t`` [s] from the state (p, v, R, w) and the reference
        sample (as :meth:`HybridController.update`)."""
        p, v, R, w = checked_inputs(t, p, v, R, w)
        one = ReferenceSample(ref.t, *(np.asarray(getattr(ref, name), dtype=float)[None]
                                       for name in ("p", "v", "a", "j", "s", "R", "w", "wdot")))
        cmd = self._batch.update(np.array([t]), p[None], v[None], R[None], w[None], one)
        command = Command(t, float(cmd.thrust[0]), cmd.body_rates[0], None)
        self.state = ControllerState(h=math.nan, z=_NAN3, b1=_NAN3, b2=_NAN3,
                                     eta1=float(self._batch.eta1[0]))
        self.last = BaselineStep(command)
        return command

    def logged(self) -> tuple[float, float, np.ndarray, float, bool]:
        """As :meth:`HybridController.logged`: NaN for h, z, b1, b2 and the Lyapunov value, eta1
        about the law's desired attitude, never a jump."""
        return math.nan, self.state.eta1, _NAN9, math.nan, False
