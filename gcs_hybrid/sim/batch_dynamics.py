"""The simulated vehicle of :mod:`gcs_hybrid.sim.dynamics` for N flights at once.

Flight i is the plant ``make_plant(vehicles[i], plants[i], t0)``: the same formulas (the shared
functions of :mod:`gcs_hybrid.sim.dynamics`) on arrays over the flights, on the same physics grid
t0 + k / physics_rate_hz (one rate for the batch), with the same steps: :meth:`advance` takes a
set of flights from their own current times to ``t_end``, so a flight's steps are split only at
its own event times, exactly as its single plant's are. Every numeric value of the vehicle and
plant configs may differ between flights (mass, limits, lag, inertia, thrust efficiency, initial
state, disturbance and its steps), and so may ``saturate``, ``lag`` and ``floor``.

Frames and units as in :mod:`gcs_hybrid.sim.dynamics`: NED, FRD, SI, q scalar first.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.config import PlantConfig, VehicleConfig
from gcs_hybrid.rotations import E3, quat_to_matrix
from gcs_hybrid.sim import compiled_rate as rate
from gcs_hybrid.sim.compiled_rate import load_rate_step
from gcs_hybrid.sim.compiled_torque import NG, Bind, load_torque_step
from gcs_hybrid.sim.dynamics import (
    _chunk_coefficients,
    _Disturbance,
    _Grid,
    _initial_state,
    _rate_chunk_nodes,
    _torque_step,
    _translation,
    bounded_cache,
)
from gcs_hybrid.sim.rows import rows


@dataclass
class BatchPlantState:
    """The true states of N flights at their times ``t`` (N,) [s]: ``p`` [m], ``v`` [m/s]
    (N, 3) NED, ``q`` (N, 4) unit quaternions body (FRD) -> NED, ``w`` (N, 3) [rad/s FRD],
    ``thrust_N`` (N,) the actual thrust [N]."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    w: np.ndarray
    thrust_N: np.ndarray

    @property
    def R(self) -> np.ndarray:
        """R(q) (N, 3, 3), body (FRD) -> NED (eq. 2)."""
        return quat_to_matrix(self.q)


def _common(plants: Sequence[PlantConfig], name: str) -> object:
    values = {getattr(p, name) for p in plants}
    if len(values) != 1:
        raise ValueError(f"plant.{name}: the flights of one batch need the same value, got "
                         f"{sorted(values)}")
    return values.pop()


class _BatchPlantBase:
    """Shared machinery: the stacked states and constants, the grid, the floor, the
    disturbance."""

    def __init__(self, vehicles: Sequence[VehicleConfig], plants: Sequence[PlantConfig],
                 t0: float = 0.0) -> None:
        if not plants or len(vehicles) != len(plants):
            raise ValueError(f"plants: expected one per vehicle and at least one, got "
                             f"{len(plants)} plants for {len(vehicles)} vehicles")
        rate = float(_common(plants, "physics_rate_hz"))  # type: ignore[arg-type]
        n = len(plants)
        states = [_initial_state(v, p, t0) for v, p in zip(vehicles, plants, strict=True)]
        q = np.array([s.q for s in states])
        self._state = BatchPlantState(
            t=np.full(n, float(t0)), p=np.array([s.p for s in states]),
            v=np.array([s.v for s in states]),
            q=q / np.linalg.norm(q, axis=1, keepdims=True), w=np.array([s.w for s in states]),
            thrust_N=np.array([s.thrust_N for s in states]))
        self._grid = _Grid(float(t0), 1.0 / rate)
        self._disturbances = [_Disturbance(p) for p in plants]
        width = max(len(d.times) for d in self._disturbances)
        self._step_times = np.full((n, width), np.inf)  # padding: never reached
        self._b_values = np.zeros((n, width + 1, 3))
        for i, d in enumerate(self._disturbances):
            self._step_times[i, :len(d.times)] = d.times
            self._b_values[i, :len(d.values)] = d.values
        self._accel_per_N = np.array([p.thrust_efficiency / v.mass_kg
                                      for v, p in zip(vehicles, plants, strict=True)])
        self._g = np.array([v.gravity_m_s2 for v in vehicles])[:, None] * E3
        self._max_thrust = np.array([v.max_thrust_N for v in vehicles])
        self._max_rate = np.array([v.max_rate_rad_s for v in vehicles])
        self._saturate = np.array([p.saturate for p in plants])
        self._floor = np.array([p.floor for p in plants])

    @property
    def state(self) -> BatchPlantState:
        """The current states (the plant's own arrays: read, do not modify)."""
        return self._state

    def _gravity_and_disturbance(self, idx: np.ndarray, t: float) -> np.ndarray:
        """g e3 + b(t) [m/s^2, NED] of flights ``idx`` (M, 3)."""
        g = self._g.take(idx, axis=0)
        if not self._step_times.shape[1]:  # no steps: b is each flight's constant
            return g + self._b_values[:, 0].take(idx, axis=0)
        k = np.sum(self._step_times.take(idx, axis=0) <= t, axis=1)
        return g + self._b_values[idx, k]

    def advance(self, idx: np.ndarray, t_end: float, thrust: np.ndarray,
                vec: np.ndarray) -> None:
        """Integrate flights ``idx`` (M,) (distinct) from their current times to ``t_end`` [s],
        each holding its command: thrust [N] (M,) and ``vec`` (M, 3), the body-rate set point
        [rad/s FRD] (rate plant) or the torque [N m FRD] (torque plant).

        Raises ValueError, naming the flight, for a non-finite command or a ``t_end`` earlier
        than a flight's time.
        """
        if not math.isfinite(float(thrust.sum()) + float(vec.sum())):  # one is not (or huge)
            bad = ~(np.isfinite(thrust) & np.all(np.isfinite(vec), axis=1))
            if np.any(bad):
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(f"command of flight {int(idx[i])}: expected finite numbers, "
                                 f"got thrust {thrust[i]!r}, {vec[i].tolist()!r}")
        t_now = self._state.t[idx]
        latest = float(t_now.max(initial=-np.inf))
        if not math.isfinite(t_end) or t_end < latest:
            raise ValueError(f"t_end: {t_end!r} s is not a finite time at or after the "
                             f"flights' times (latest {latest!r} s)")
        thrust = np.where(self._saturate[idx],
                          np.minimum(np.maximum(thrust, 0.0), self._max_thrust[idx]), thrust)
        together = len(idx) and float(t_now.min()) == latest
        for t in [latest] if together else np.unique(t_now).tolist():
            # flights at one time share their steps
            sel = slice(None) if together else t_now == t
            sub = idx[sel]
            for key, hs, t_next in self._grid.pieces(t, float(t_end)):
                if len(hs):
                    self._integrate(sub, key, hs, thrust[sel], vec[sel], t, t_next)
                self._state.t[sub] = t = t_next

    def _integrate(self, idx: np.ndarray, key: object, hs: np.ndarray, thrust: np.ndarray,
                   vec: np.ndarray, t: float, t_end: float) -> None:
        raise NotImplementedError

    def _finish_translation(self, idx: np.ndarray, t: float, t_end: float, hs: np.ndarray,
                            offsets: np.ndarray, v_nodes: np.ndarray,
                            p_nodes: np.ndarray) -> None:
        """Add the disturbance steps inside (t, t_end] and set p, v of flights ``idx`` from the
        free-flight nodes (M, n + 1, 3), walking the floor where it matters."""
        st = self._state
        if self._step_times.shape[1]:
            step_times = self._step_times.take(idx, axis=0)
            stepped = np.any((t < step_times) & (step_times <= t_end), axis=1)
            for j in np.flatnonzero(stepped).tolist():
                self._disturbances[idx[j]].add_jumps(t, t_end, offsets, v_nodes[j], p_nodes[j])
        p_end, v_end = p_nodes[:, -1], v_nodes[:, -1]
        walk = self._floor[idx] & (p_nodes[:, :, 2].max(axis=1) >= 0.0)
        for j in np.flatnonzero(walk).tolist():
            i = idx[j]
            p_end[j], v_end[j] = _translation(True, st.p[i], st.v[i], hs, v_nodes[j], p_nodes[j])
        out = rows(idx, len(st.t))
        st.p[out], st.v[out] = p_end, v_end


class BatchRatePlant(_BatchPlantBase):
    """N :class:`gcs_hybrid.sim.dynamics.RatePlant` flights: thrust and body-rate commands through
    first-order lags, clipped with ``plant.saturate``, each flight with its own lag pole."""

    def __init__(self, vehicles: Sequence[VehicleConfig], plants: Sequence[PlantConfig],
                 t0: float = 0.0) -> None:
        super().__init__(vehicles, plants, t0)
        lams = np.array([v.lag_rad_s for v in vehicles])
        self._lams, self._lam_index = np.unique(lams, return_inverse=True)
        self._lag = np.array([p.lag for p in plants])
        self._cache: dict[object, tuple] = {}
        self._tables: dict[object, np.ndarray] = {}

    def _coefficients(self, key: object, hs: np.ndarray,
                      idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(magnus, decay) of flights ``idx`` (or one row shared by all), weights, offsets."""
        def make() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            coefs = [_chunk_coefficients(hs, lam) for lam in self._lams.tolist()]
            return (np.array([c.magnus for c in coefs]), np.array([c.decay for c in coefs]),
                    coefs[0].weights, coefs[0].offsets)

        entry = bounded_cache(self._cache, key, make)
        magnus, decay, weights, offsets = entry
        if len(self._lams) > 1:
            lam_i = self._lam_index[idx]
            magnus, decay = magnus[lam_i], decay[lam_i]
        return magnus, decay, weights, offsets

    def _integrate(self, idx: np.ndarray, key: object, hs: np.ndarray, thrust: np.ndarray,
                   rates: np.ndarray, t: float, t_end: float) -> None:
        st = self._state
        n = len(hs)
        saturate = self._saturate[idx]
        if saturate.any():
            limits = self._max_rate.take(idx, axis=0)
            rates = np.where(saturate[:, None], np.clip(rates, -limits, limits), rates)
        w0, thrust0 = st.w.take(idx, axis=0), st.thrust_N[idx]
        instant = ~self._lag[idx]  # without lag the command acts at once
        if instant.any():
            w0, thrust0 = np.where(instant[:, None], rates, w0), np.where(instant, thrust, thrust0)
        compiled = load_rate_step()
        if compiled is not None:
            self._compiled_chunk(compiled, idx, key, hs, (thrust, rates), (thrust0, w0), t,
                                 t_end)
            return
        magnus, decay, weights, offsets = self._coefficients(key, hs, idx)
        # The lags' exact solution for a constant command: w(s) = wc + d e^(-lam s), likewise T.
        d = w0 - rates
        dthrust = thrust0 - thrust
        basis = np.empty((len(idx), 3, 3))  # columns w_cmd, d, w_cmd x d
        basis[:, :, 0], basis[:, :, 1] = rates, d
        (c0, c1, c2), (d0, d1, d2) = rates.T, d.T
        basis[:, 0, 2], basis[:, 1, 2], basis[:, 2, 2] = (c1 * d2 - c2 * d1, c2 * d0 - c0 * d2,
                                                          c0 * d1 - c1 * d0)
        q_nodes, v_nodes, p_nodes = _rate_chunk_nodes(
            magnus, decay, weights, n, st.q[idx], basis, thrust[:, None], dthrust[:, None],
            self._accel_per_N[idx, None], st.v[idx], st.p[idx],
            self._gravity_and_disturbance(idx, t))
        q_end = q_nodes[..., -1, :]
        self._finish_translation(idx, t, t_end, hs, offsets, v_nodes, p_nodes)
        st.q[idx] = q_end / np.sqrt(np.sum(q_end * q_end, axis=1, keepdims=True))
        e_end = decay[:, n]
        st.w[idx] = rates + d * e_end[:, None]
        st.thrust_N[idx] = thrust + dthrust * e_end


    def _step_tables(self, key: object, hs: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """The chunk's per-step inputs (:func:`~gcs_hybrid.sim.compiled_rate.step_table`) of
        flights ``idx``: one (m, NS) table when the batch has one lag, else (M, m, NS)."""
        tables = bounded_cache(self._tables, key, lambda: np.array(
            [rate.step_table(hs, lam) for lam in self._lams.tolist()]))
        if len(self._lams) == 1:
            return tables[0]
        return np.ascontiguousarray(tables[self._lam_index[idx]])

    def _compiled_chunk(self, chunk: rate.Chunk, idx: np.ndarray, key: object, hs: np.ndarray,
                        command: tuple[np.ndarray, np.ndarray],
                        start: tuple[np.ndarray, np.ndarray], t: float, t_end: float) -> None:
        """The steps ``hs`` of flights ``idx`` by the compiled step, from their thrust and body
        rates ``start`` (after the lag, or the command without one) under ``command``."""
        st = self._state
        x = np.concatenate((st.q.take(idx, axis=0), start[1], st.v.take(idx, axis=0),
                            st.p.take(idx, axis=0), start[0][:, None]), axis=1)
        g = np.empty((len(idx), rate.NG))
        g[:, rate.G_THRUST], g[:, rate.G_RATES] = command
        g[:, rate.G_ACCEL] = self._accel_per_N[idx]
        g[:, rate.G_GRAVITY] = self._gravity_and_disturbance(idx, t)
        nodes = rate.chunk_nodes(chunk, x, g, self._step_tables(key, hs, idx))
        offsets = np.concatenate(([0.0], np.cumsum(hs)))
        self._finish_translation(idx, t, t_end, hs, offsets, nodes[:, :, rate.X_V],
                                 nodes[:, :, rate.X_P])
        end = nodes[:, -1]
        out = rows(idx, len(st.t))
        st.q[out], st.w[out] = end[:, rate.X_Q], end[:, rate.X_W]
        st.thrust_N[idx] = end[:, rate.X_T]


class BatchTorquePlant(_BatchPlantBase):
    """N :class:`gcs_hybrid.sim.dynamics.TorquePlant` flights: the rigid body of eqs. (4a)-(4d) by
    RK4 per step, each flight with its own inertia."""

    def __init__(self, vehicles: Sequence[VehicleConfig], plants: Sequence[PlantConfig],
                 t0: float = 0.0) -> None:
        super().__init__(vehicles, plants, t0)
        self._J = np.array([v.inertia_kg_m2 for v in vehicles], dtype=float)

    def _integrate(self, idx: np.ndarray, key: object, hs: np.ndarray, thrust: np.ndarray,
                   torque: np.ndarray, t: float, t_end: float) -> None:
        st = self._state
        st.thrust_N[idx] = thrust
        k = -self._accel_per_N[idx] * thrust
        n = len(hs)
        v_nodes = np.empty((len(idx), n + 1, 3))
        p_nodes = np.empty((len(idx), n + 1, 3))
        v_nodes[:, 0], p_nodes[:, 0] = st.v[idx], st.p[idx]
        compiled = load_torque_step()
        if compiled is None:
            q, w = self._numpy_steps(idx, hs, torque, k, v_nodes, p_nodes)
        else:
            q, w = self._compiled_steps(compiled[1], idx, hs, torque, k, v_nodes, p_nodes)
        offsets = np.concatenate(([0.0], np.cumsum(hs)))
        g = self._gravity_and_disturbance(idx, t)
        v_nodes += offsets[None, :, None] * g[:, None, :]
        p_nodes += (0.5 * offsets**2)[None, :, None] * g[:, None, :]
        self._finish_translation(idx, t, t_end, hs, offsets, v_nodes, p_nodes)
        st.q[idx], st.w[idx] = q, w

    def _compiled_steps(self, bind: Bind, idx: np.ndarray, hs: np.ndarray, torque: np.ndarray,
                        k: np.ndarray, v_nodes: np.ndarray, p_nodes: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
        """The RK4 steps ``hs`` of flights ``idx`` on the compiled step: the nodes of v and p
        (without g + b) filled in, the final (q, w) returned."""
        st = self._state
        x = np.concatenate((st.q[idx], st.w[idx], st.v[idx], st.p[idx]), axis=1)
        g = np.empty((len(idx), NG))
        g[:, 0:3], g[:, 3:6], g[:, 6] = self._J[idx], torque, k
        y = np.empty_like(x)
        forward, back = bind(x, g, y), bind(y, g, x)
        out = x
        for i, h in enumerate(hs.tolist()):  # x -> y -> x ...
            g[:, 7] = h
            if out is x:
                forward()
                out = y
            else:
                back()
                out = x
            v_nodes[:, i + 1], p_nodes[:, i + 1] = out[:, 7:10], out[:, 10:13]
        return out[:, 0:4].copy(), out[:, 4:7].copy()

    def _numpy_steps(self, idx: np.ndarray, hs: np.ndarray, torque: np.ndarray, k: np.ndarray,
                     v_nodes: np.ndarray, p_nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_compiled_steps` on NumPy arrays over the flights (no compiler here)."""
        st = self._state
        inertia, moment = tuple(self._J[idx].T), tuple(torque.T)
        q, w, v, p = (list(x[idx].T) for x in (st.q, st.w, st.v, st.p))
        for i, h in enumerate(hs.tolist()):
            q, w, v, p = _torque_step(q, w, v, p, h, inertia, moment, k, np.sqrt)
            v_nodes[:, i + 1], p_nodes[:, i + 1] = np.stack(v, axis=1), np.stack(p, axis=1)
        return np.stack(q, axis=1), np.stack(w, axis=1)


def make_batch_plant(vehicles: Sequence[VehicleConfig], plants: Sequence[PlantConfig],
                     t0: float = 0.0) -> BatchRatePlant | BatchTorquePlant:
    """The batched plant of ``plant.model`` (``rate`` or ``torque``, the same for every flight),
    every flight starting at ``t0`` [s] from its configured initial state."""
    model = _common(plants, "model")
    if model == "rate":
        return BatchRatePlant(vehicles, plants, t0)
    if model == "torque":
        return BatchTorquePlant(vehicles, plants, t0)
    raise ValueError(f"plant.model: expected 'rate' or 'torque', got {model!r}")
