"""The torque plant's RK4 step compiled, for the batched simulator.

:func:`~gcs_hybrid.sim.dynamics._torque_step` (eqs. 4a-4d by one classical RK4 step) is written
once on components: the single plant runs it on floats, and here CasADi traces it on symbols,
generates it as C with a batched entry point and compiles it (cached:
:mod:`gcs_hybrid.control.kernel_cache`), so that one ctypes call steps N flights where NumPy
took some 400 array operations a step. The numbers equal the NumPy path's to round-off
(``tests/test_batch_sim.py`` holds each batched flight to its single plant). Where nothing can be
compiled :func:`load_torque_step` is None and the batch steps on NumPy.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np

from gcs_hybrid.control.kernel import batch_entries, ctypes_entry
from gcs_hybrid.control.kernel_cache import compiled_library
from gcs_hybrid.sim.dynamics import _torque_step

#: The state x of one flight: q (4, scalar first), w (3) [rad/s FRD], v (3) [m/s NED], p (3) [m].
NX = 13
#: The step's inputs g: inertia (3) [kg m^2], torque (3) [N m FRD], k = -T eff / m [m/s^2], h [s].
NG = 8

#: step(x, g, out): x (n, NX), g (n, NG) -> out (n, NX), one RK4 step of g's h for each flight.
Step = Callable[[np.ndarray, np.ndarray, np.ndarray], None]
#: bind(x, g, out) -> a function of no arguments evaluating ``step`` on those buffers.
Bind = Callable[[np.ndarray, np.ndarray, np.ndarray], Callable[[], int]]


def build_step() -> object:
    """The CasADi function ``torque_step(x, g) -> x'`` of :func:`_torque_step`."""
    import casadi as ca

    x, g = ca.SX.sym("x", NX), ca.SX.sym("g", NG)
    q, w, v, p = ([x[i] for i in range(a, b)] for a, b in ((0, 4), (4, 7), (7, 10), (10, 13)))
    inertia, torque = [g[i] for i in range(3)], [g[i] for i in range(3, 6)]
    q, w, v, p = _torque_step(q, w, v, p, g[7], inertia, torque, g[6], ca.sqrt)
    return ca.Function("torque_step", [x, g], [ca.vertcat(*q, *w, *v, *p)])


@cache
def load_torque_step() -> tuple[Step, Bind] | None:
    """``(step, bind)`` on the compiled library, or None where none can be compiled."""
    f = build_step()
    lib = compiled_library("torque_step", [f], batch_entries((f,)))
    if lib is None:
        return None
    return ctypes_entry(lib.torque_step_batch, NX, NG, NX)
