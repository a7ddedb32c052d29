"""Forward-mode automatic differentiation over small numpy arrays.

A :class:`Jet` carries a value ``val`` and ``k`` tangents ``tan`` (leading axis, shape
``(k,) + val.shape``): the directional derivatives of the value along ``k`` seed directions.
Every operation propagates them by the chain rule, so derivatives are exact to round-off (no
finite differences). Arithmetic operators, ``@`` and the numpy ufuncs listed in ``_UNARY``
work on Jets and on plain arrays alike, as do the helpers :func:`cross`, :func:`dot`,
:func:`skew`, :func:`vee`, :func:`outer`, :func:`transpose`, :func:`column`; code written with them
runs unchanged on either, which is how the full level differentiates the kinematic level.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs_hybrid import rotations

_UNARY = {
    np.arctan: lambda x: 1.0 / (1.0 + x * x),
    np.tanh: lambda x: 1.0 - np.tanh(x) ** 2,
    np.sqrt: lambda x: 0.5 / np.sqrt(x),
    np.log: lambda x: 1.0 / x,
    np.exp: np.exp,
    np.sin: np.cos,
    np.cos: lambda x: -np.sin(x),
}


def _lift(tan: np.ndarray, ndim: int) -> np.ndarray:
    """Insert axes after the tangent axis so ``tan`` broadcasts against a value of ``ndim``."""
    missing = ndim + 1 - tan.ndim
    if missing <= 0:
        return tan
    return tan.reshape(tan.shape[:1] + (1,) * missing + tan.shape[1:])


class Jet:
    """A value with ``k`` exact directional derivatives (forward-mode AD)."""

    __slots__ = ("val", "tan")
    __array_ufunc__ = None  # numpy defers ``ndarray op Jet`` to the Jet's reflected operator

    def __init__(self, val: Any, tan: Any) -> None:
        self.val = val if type(val) is np.ndarray else np.asarray(val, dtype=float)
        self.tan = tan if type(tan) is np.ndarray else np.asarray(tan, dtype=float)

    @property
    def k(self) -> int:
        return self.tan.shape[0]

    @property
    def shape(self) -> tuple[int, ...]:
        return self.val.shape

    @property
    def T(self) -> Jet:  # noqa: N802 (numpy's name)
        return transpose(self)

    def __getitem__(self, idx: Any) -> Jet:
        idx = idx if isinstance(idx, tuple) else (idx,)
        return Jet(self.val[idx], self.tan[(slice(None),) + idx])

    def __neg__(self) -> Jet:
        return Jet(-self.val, -self.tan)

    def __add__(self, other: Any) -> Jet:
        if isinstance(other, Jet):
            val = self.val + other.val
            n = val.ndim
            return Jet(val, _lift(self.tan, n) + _lift(other.tan, n))
        val = self.val + other
        if val.shape == self.val.shape:
            return Jet(val, self.tan)
        return Jet(val, np.broadcast_to(_lift(self.tan, val.ndim), (self.k,) + val.shape))

    __radd__ = __add__

    def __sub__(self, other: Any) -> Jet:
        if isinstance(other, Jet):
            val = self.val - other.val
            n = val.ndim
            return Jet(val, _lift(self.tan, n) - _lift(other.tan, n))
        return self + (-other)

    def __rsub__(self, other: Any) -> Jet:
        return (-self) + other

    def __mul__(self, other: Any) -> Jet:
        if isinstance(other, Jet):
            sv, ov = self.val, other.val
            val = sv * ov
            n = val.ndim
            return Jet(val, _lift(self.tan, n) * ov + sv * _lift(other.tan, n))
        val = self.val * other
        return Jet(val, _lift(self.tan, val.ndim) * other)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> Jet:
        if isinstance(other, Jet):
            val = self.val / other.val
            return Jet(val, (_lift(self.tan, val.ndim) - val * _lift(other.tan, val.ndim))
                       / other.val)
        val = self.val / other
        return Jet(val, _lift(self.tan, val.ndim) / other)

    def __rtruediv__(self, other: Any) -> Jet:
        val = other / self.val
        return Jet(val, -val * _lift(self.tan, val.ndim) / self.val)

    def __pow__(self, n: int) -> Jet:
        return Jet(self.val ** n, n * self.val ** (n - 1) * self.tan)

    def __matmul__(self, other: Any) -> Jet:
        if isinstance(other, Jet):
            return Jet(self.val @ other.val,
                       _matmul_tan_left(self.tan, other.val)
                       + _matmul_tan_right(self.val, other.tan))
        return Jet(self.val @ other, _matmul_tan_left(self.tan, np.asarray(other)))

    def __rmatmul__(self, other: Any) -> Jet:
        other = np.asarray(other)
        return Jet(other @ self.val, _matmul_tan_right(other, self.tan))

    def apply(self, fn: Any) -> Jet:
        """``fn(self)`` for a ufunc in ``_UNARY`` (arctan, tanh, sqrt, log, exp, sin, cos)."""
        return Jet(fn(self.val), _UNARY[fn](self.val) * self.tan)

    def __repr__(self) -> str:
        return f"Jet(val={self.val!r}, k={self.k})"


def _matmul_tan_left(tan_a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Tangents of ``a @ b`` from those of ``a`` (``b`` constant)."""
    return tan_a @ b


def _matmul_tan_right(a: np.ndarray, tan_b: np.ndarray) -> np.ndarray:
    """Tangents of ``a @ b`` from those of ``b`` (``a`` constant)."""
    if tan_b.ndim == 2:  # b is a vector: (a @ b_i) for each tangent i
        return tan_b @ a.T if a.ndim == 2 else tan_b @ a
    return a @ tan_b


def fn(f: Any, x: Any) -> Any:
    """Apply the ufunc ``f`` to a Jet or an array."""
    return x.apply(f) if isinstance(x, Jet) else f(x)


def value(x: Any) -> np.ndarray:
    """The value of a Jet, or the array itself."""
    return x.val if isinstance(x, Jet) else np.asarray(x)


def transpose(m: Any) -> Any:
    """Matrix transpose of a Jet or an array."""
    if isinstance(m, Jet):
        return Jet(m.val.T, np.swapaxes(m.tan, -1, -2))
    return np.asarray(m).T


def skew(w: Any) -> Any:
    """S(w) (linear, so a Jet's tangents map through S too)."""
    if isinstance(w, Jet):
        return Jet(rotations.skew(w.val), rotations.skew(w.tan))
    return rotations.skew(w)


def vee(m: Any) -> Any:
    """Inverse of :func:`skew` (linear)."""
    if isinstance(m, Jet):
        return Jet(rotations.vee(m.val), rotations.vee(m.tan))
    return rotations.vee(m)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def cross(a: Any, b: Any) -> Any:
    """a x b for 3-vectors (Jets or arrays). Tangent rows: a_i x b = a_i S(b) and
    a x b_i = -b_i S(a) (row-vector forms of S(a) b = a x b)."""
    ja, jb = isinstance(a, Jet), isinstance(b, Jet)
    if not (ja or jb):
        return _cross(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    av, bv = value(a), value(b)
    if ja and jb:
        tan = a.tan @ rotations.skew(bv) - b.tan @ rotations.skew(av)
    elif ja:
        tan = a.tan @ rotations.skew(bv)
    else:
        tan = -(b.tan @ rotations.skew(av))
    return Jet(_cross(av, bv), tan)


def dot(a: Any, b: Any) -> Any:
    """a . b for 3-vectors (Jets or arrays)."""
    return a @ b


def outer(a: Any, b: Any) -> Any:
    """a b^T for 3-vectors (Jets or arrays)."""
    ja, jb = isinstance(a, Jet), isinstance(b, Jet)
    av, bv = value(a), value(b)
    val = np.multiply.outer(av, bv)
    if not (ja or jb):
        return val
    tan = 0.0
    if ja:
        tan = tan + a.tan[:, :, None] * bv
    if jb:
        tan = tan + av[:, None] * b.tan[:, None, :]
    return Jet(val, tan)


def column(m: Any, i: int) -> Any:
    """Column ``i`` of a matrix (Jet or array)."""
    return m[:, i]
