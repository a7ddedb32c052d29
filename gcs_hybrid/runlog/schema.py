"""The columns of each table log, in one place: written and read by name.

A :class:`Schema` is a sequence of named quantities (a scalar, or the components of a vector):
``p`` is the three columns ``p_x, p_y, p_z``. Writers fill a row (or a block of rows) by
quantity name; readers take a column or a quantity by name. No code indexes a log by position.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

XYZ = ("x", "y", "z")
WXYZ = ("w", "x", "y", "z")


@dataclass(frozen=True)
class Schema:
    """Named quantities, in column order: each maps to its columns."""

    quantities: tuple[tuple[str, tuple[str, ...]], ...]
    columns: tuple[str, ...] = field(init=False)
    _spans: Mapping[str, slice] = field(init=False, repr=False)
    _index: Mapping[str, int] = field(init=False, repr=False)
    #: (quantity, its column index for a scalar or its slice for a vector), in column order.
    _slots: tuple[tuple[str, int | slice], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        columns, spans, start = [], {}, 0
        for name, cols in self.quantities:
            columns.extend(cols)
            spans[name] = slice(start, start + len(cols))
            start += len(cols)
        if len(set(columns)) != len(columns) or len(spans) != len(self.quantities):
            raise ValueError("a schema names each column and quantity once")
        object.__setattr__(self, "columns", tuple(columns))
        object.__setattr__(self, "_spans", spans)
        object.__setattr__(self, "_index", {c: i for i, c in enumerate(columns)})
        object.__setattr__(self, "_slots", tuple(
            (name, sl.start if sl.stop - sl.start == 1 else sl) for name, sl in spans.items()))

    @classmethod
    def of(cls, *items: str | tuple[str, tuple[str, ...]]) -> Schema:
        """A schema from scalars (``"t"``) and vectors (``("p", XYZ)``: ``p_x, p_y, p_z``)."""
        return cls(tuple((item, (item,)) if isinstance(item, str)
                         else (item[0], tuple(f"{item[0]}_{s}" for s in item[1]))
                         for item in items))

    def select(self, *names: str) -> Schema:
        """The schema of quantities ``names`` alone, in this schema's order (a table that keeps
        only their columns)."""
        unknown = set(names) - self._spans.keys()
        if unknown:
            raise KeyError(f"select: no quantity {sorted(unknown)}")
        return Schema(tuple(q for q in self.quantities if q[0] in names))

    @property
    def width(self) -> int:
        return len(self.columns)

    def index(self, column: str) -> int:
        """The position of ``column`` (KeyError naming it if absent)."""
        return self._index[column]

    def span(self, quantity: str) -> slice:
        """The columns of ``quantity``, as a slice of a row."""
        return self._spans[quantity]

    def slot(self, quantity: str) -> int | slice:
        """Where ``quantity`` is in a row: its column index (a scalar) or its columns' slice (a
        vector), for a writer that fills a preallocated row in place at every step."""
        sl = self._spans[quantity]
        return sl.start if sl.stop - sl.start == 1 else sl

    def fill(self, out: np.ndarray, **values: Any) -> None:
        """Write every quantity into ``out``: one row (``(width,)``) or a block (``(M, width)``,
        each value with a leading axis of M). Every quantity must be given, by name."""
        spans = self._spans
        if values.keys() != spans.keys():
            missing, extra = spans.keys() - values.keys(), values.keys() - spans.keys()
            raise KeyError(f"row quantities: missing {sorted(missing)}, unknown {sorted(extra)}")
        for name, where in self._slots:
            out[..., where] = values[name]

    def row(self, **values: Any) -> np.ndarray:
        """One row, every quantity given by name."""
        out = np.empty(self.width)
        self.fill(out, **values)
        return out

    def column(self, table: np.ndarray, name: str) -> np.ndarray:
        """Column ``name`` of a table written with this schema."""
        return table[:, self._index[name]]

    def quantity(self, table: np.ndarray, name: str) -> np.ndarray:
        """The columns of quantity ``name`` (``(N,)`` for a scalar, ``(N, k)`` for a vector)."""
        sl = self._spans[name]
        return table[:, sl.start] if sl.stop - sl.start == 1 else table[:, sl]


#: control.csv, a row per control step (ground station and lockstep alike), frames NED / FRD:
#: run time [s]; the measured (flight) or true (lockstep) position [m], velocity [m/s] and
#: attitude quaternion (scalar first); the reference position [m]; the controller's h, eta1;
#: the command (thrust [N], body rates [rad/s]); the controller's view (est_p, est_v: the state
#: predicted to when the command acts); body rates [rad/s] and thrust [N] (true in lockstep, the
#: modelled response in flight); the controller's z, b1, b2, Lyapunov value; the frame's
#: capture and receive times and the setpoint's send time [s of run time].
CONTROL = Schema.of(
    "t", ("p", XYZ), ("v", XYZ), ("q", WXYZ), ("pd", XYZ), "h", "eta1", "thrust_cmd_N",
    ("w_cmd", XYZ), ("est_p", XYZ), ("est_v", XYZ), ("w", XYZ), "thrust_N", ("z", XYZ),
    ("b1", XYZ), ("b2", XYZ), "lyapunov", "t_capture_s", "t_receive_s", "t_send_s",
)

#: state.csv of the SITL vehicle, a row per state-log period: vehicle time [s], the true
#: position [m], velocity [m/s] (NED), attitude (scalar first), body rates [rad/s], thrust [N];
#: the command it holds (thrust [N], body rates [rad/s]); armed, PX4 main / sub mode, landed.
STATE = Schema((
    ("t", ("t_s",)), ("p", ("x_m", "y_m", "z_m")), ("v", ("vx_m_s", "vy_m_s", "vz_m_s")),
    ("q", ("qw", "qx", "qy", "qz")), ("w", ("p_rad_s", "q_rad_s", "r_rad_s")),
    ("thrust", ("thrust_N",)), ("cmd_thrust", ("cmd_thrust_N",)),
    ("cmd_w", ("cmd_p_rad_s", "cmd_q_rad_s", "cmd_r_rad_s")), ("armed", ("armed",)),
    ("main_mode", ("main_mode",)), ("sub_mode", ("sub_mode",)), ("landed", ("landed",)),
))
