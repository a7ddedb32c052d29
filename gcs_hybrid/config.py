"""Configuration: YAML -> validated, frozen dataclasses.

Every section is a dataclass; :func:`load_config` reads a YAML file, applies dotted-key overrides
(``{"vehicle.mass_kg": 0.03}``), rejects unknown keys and checks every value, naming the key and
what was expected. Units are SI, angles are radians inside the code; keys ending in ``_deg`` are
the only degrees and are converted by the properties below.
"""

from __future__ import annotations

import dataclasses
import functools
import ipaddress
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from gcs_hybrid.errors import ConfigError
from gcs_hybrid.mavlink.endpoint import Endpoint, Kind, parse_endpoint


def ensure(cond: bool, key: str, expected: str, value: Any) -> None:
    """Raise a one-line ConfigError naming ``key``, what was ``expected`` and ``value``, unless
    ``cond``."""
    if not cond:
        raise ConfigError(f"{key}: expected {expected}, got {value!r}")


def _check_gains(section: Any, key: str, names: tuple[str, ...], zero_ok: bool = False) -> None:
    """Each named gain of ``section`` > 0 (>= 0 with ``zero_ok``), else a ConfigError."""
    for name in names:
        value = getattr(section, name)
        ensure(value >= 0 if zero_ok else value > 0, f"{key}.{name}",
               "a gain >= 0" if zero_ok else "a gain > 0", value)


@dataclass(frozen=True)
class VehicleConfig:
    """The vehicle as the controller and the plant see it (defaults: the identified Blade mQX)."""

    mass_kg: float = 0.08
    max_thrust_N: float = 1.37
    max_rate_deg_s: tuple[float, float, float] = (200.0, 200.0, 300.0)
    lag_pole_hz: float = 1.5
    #: Diagonal inertia [kg m^2] for the torque-input model; not identified in the paper, a
    #: plausible value for an 80 g, 11 cm radius quadrotor.
    inertia_kg_m2: tuple[float, float, float] = (6.0e-5, 6.0e-5, 1.1e-4)
    #: Piecewise-linear thrust map: normalised command (0..1, increasing) -> fraction of
    #: max_thrust_N (0..1, increasing, ending at 1). The default is linear.
    thrust_map_normalized: tuple[float, ...] = (0.0, 1.0)
    thrust_map_fraction: tuple[float, ...] = (0.0, 1.0)
    gravity_m_s2: float = 9.81

    def validate(self, key: str) -> None:
        ensure(self.mass_kg > 0, f"{key}.mass_kg", "a mass > 0 kg", self.mass_kg)
        ensure(self.max_thrust_N > 0, f"{key}.max_thrust_N", "a thrust > 0 N", self.max_thrust_N)
        ensure(all(r > 0 for r in self.max_rate_deg_s), f"{key}.max_rate_deg_s",
               "three rates > 0 deg/s", self.max_rate_deg_s)
        ensure(self.lag_pole_hz > 0, f"{key}.lag_pole_hz", "a pole > 0 Hz", self.lag_pole_hz)
        ensure(all(i > 0 for i in self.inertia_kg_m2), f"{key}.inertia_kg_m2",
               "three inertias > 0 kg m^2", self.inertia_kg_m2)
        xs, ys = self.thrust_map_normalized, self.thrust_map_fraction
        ensure(len(xs) == len(ys) >= 2, f"{key}.thrust_map_fraction",
               f"as many points as thrust_map_normalized ({len(xs)}), at least 2", ys)
        for name, pts in (("thrust_map_normalized", xs), ("thrust_map_fraction", ys)):
            increasing = all(a < b for a, b in zip(pts, pts[1:], strict=False))
            ensure(pts[0] == 0.0 and pts[-1] == 1.0 and increasing,
                   f"{key}.{name}", "increasing values from 0 to 1", pts)
        ensure(self.gravity_m_s2 > 0, f"{key}.gravity_m_s2", "g > 0 m/s^2", self.gravity_m_s2)

    @property
    def max_rate_rad_s(self) -> tuple[float, float, float]:
        return tuple(math.radians(r) for r in self.max_rate_deg_s)  # type: ignore[return-value]

    @property
    def lag_rad_s(self) -> float:
        """Pole of the first-order actuator response, lam = 2 pi f [rad/s]."""
        return 2.0 * math.pi * self.lag_pole_hz


#: The full level's jump rules (gains.jump_rule; gcs_hybrid.control.hybrid_logic.JumpRule).
JUMP_RULES = ("v2", "paper", "bounded", "guarded")


@dataclass(frozen=True)
class GainsConfig:
    """Controller gains. Section 7's values, plus the four the paper leaves open.

    - ``beta`` in (0, kv): beta = kv/2 maximises det(P) = beta (kv - beta) for the P of eq. (18),
      the best-conditioned choice.
    - ``kq`` (eq. 29): NOTES.md measured kq < 2 as too slow (integral wind-up during the yaw flip),
      3..5 as good; 4 keeps |w_z| = kq |eps_z| <= 4 rad/s inside the 300 deg/s (5.2 rad/s) yaw
      limit.
    - ``delta`` (eq. 26) = 0.3: a hysteresis of +-35 deg around a 180 deg error, two orders of
      magnitude above the 0.2 deg mocap noise (0.0017 in eta), and wide enough that h0 decides the
      direction of the paper's 175 / 185 deg starts (|eta1| = 0.044 there).
    - ``alpha`` (path lifting, eq. 55, Euclidean form) = 0.5: leaves sqrt(2) - 0.5 = 0.91 of
      quaternion distance (about 105 deg of rotation) between two samples before the lift could
      pick the wrong sign.
    - ``jump_rule`` (full level only): ``v2`` (jump when the flip lowers V2 of eq. 46 by
      4 k delta; the proof of Theorem 3 holds), ``paper`` (h eta1 <= -delta, eq. 44b: a jump may
      raise V2), ``bounded`` (the V2 rule, or the paper's where V2 rises by at most
      ``jump_v2_bound``, dimensionless like V2) or ``guarded`` (the paper's where V2 rises by at
      most ``jump_v2_bound``); see gcs_hybrid.control.hybrid_logic.
    """

    kV0: float = 0.01
    kz: float = 0.3
    kp: float = 3.0
    kv: float = 6.0
    k: float = 3.0
    K: float = 1.0
    kw: float = 40.0
    kb1: float = 1.0
    kb2: float = 1.0
    kq: float = 4.0
    beta: float = 3.0
    delta: float = 0.3
    alpha: float = 0.5
    saturation: str = "atan"
    jump_rule: str = "v2"
    jump_v2_bound: float = 0.0

    def validate(self, key: str) -> None:
        _check_gains(self, key, ("kV0", "kz", "kp", "kv", "k", "K", "kw", "kb1", "kb2", "kq"))
        ensure(self.jump_rule in JUMP_RULES, f"{key}.jump_rule", f"one of {JUMP_RULES}",
               self.jump_rule)
        ensure(self.jump_v2_bound >= 0, f"{key}.jump_v2_bound", "a number >= 0",
               self.jump_v2_bound)
        ensure(0 < self.beta < self.kv, f"{key}.beta", f"a value in (0, kv={self.kv})", self.beta)
        ensure(0 < self.delta < 1, f"{key}.delta", "a value in (0, 1)", self.delta)
        ensure(0 < self.alpha < math.sqrt(2), f"{key}.alpha", "a value in (0, sqrt(2))", self.alpha)
        ensure(self.saturation in ("atan", "tanh"), f"{key}.saturation", "'atan' or 'tanh'",
               self.saturation)


@dataclass(frozen=True)
class GeometricGainsConfig:
    """Gains of the geometric tracking baseline on SE(3) (Lee, Leok, McClamroch 2010), per unit
    mass, for the rate-input vehicle (``controller.kind: geometric``).

    ``kx`` [1/s^2] and ``kv`` [1/s]: position and velocity gains of the thrust vector (Lee's
    k_x / m, k_v / m); ``kR`` [1/s]: the rate command per unit attitude error e_R. With the
    mQX's 1.5 Hz (9.4 rad/s) rate response, kR = 4 keeps the attitude loop below the pole and
    kx = 4, kv = 4 (critically damped at 2 rad/s) the position loop below the attitude loop.
    """

    kx: float = 4.0
    kv: float = 4.0
    kR: float = 4.0

    def validate(self, key: str) -> None:
        _check_gains(self, key, ("kx", "kv", "kR"))


@dataclass(frozen=True)
class CascadeAxisGains:
    """One axis group of the cascade's position and velocity loops (PX4's MPC_XY_* or MPC_Z_*):
    ``p`` [1/s] velocity setpoint per metre of position error (MPC_*_P); ``vel_p`` [1/s],
    ``vel_i`` [1/s^2], ``vel_d`` [1] acceleration per velocity error (MPC_*_VEL_P/I/D_ACC)."""

    p: float
    vel_p: float
    vel_i: float
    vel_d: float

    def validate(self, key: str) -> None:
        _check_gains(self, key, ("p", "vel_p"))
        _check_gains(self, key, ("vel_i", "vel_d"), zero_ok=True)


@dataclass(frozen=True)
class CascadeGainsConfig:
    """Gains of the PX4-style cascade baseline (``controller.kind: cascade``), named after the
    PX4 parameters they mirror (multicopter position and attitude control; PX4's defaults in
    brackets).

    - ``xy``: MPC_XY_P (0.95), MPC_XY_VEL_P_ACC (1.8), MPC_XY_VEL_I_ACC (0.4),
      MPC_XY_VEL_D_ACC (0.2). PX4's P and I doubled (D kept): the paper's circle turns at
      1 rad/s, where PX4's default horizontal loop (about 1 rad/s) lags it by 96 mm RMS in
      lockstep; doubled (about 2 rad/s, still a factor 3 below the attitude loop) it tracks at
      23 mm.
    - ``z``: MPC_Z_P (1.0), MPC_Z_VEL_P_ACC (4.0), MPC_Z_VEL_I_ACC (2.0), MPC_Z_VEL_D_ACC (0.0).
    - ``roll_p``, ``pitch_p``, ``yaw_p`` [1/s]: MC_ROLL_P (6.5), MC_PITCH_P (6.5), MC_YAW_P
      (2.8), rate per radian of quaternion error. Kept: against the mQX's 1.5 Hz (9.4 rad/s)
      rate response a 6.5 rad/s attitude loop keeps 55 deg of phase margin.
    - ``tilt_max_deg``: MPC_TILTMAX_AIR (45 deg), the largest tilt the thrust vector may ask.
    """

    xy: CascadeAxisGains = field(default_factory=lambda: CascadeAxisGains(1.9, 3.6, 0.8, 0.2))
    z: CascadeAxisGains = field(default_factory=lambda: CascadeAxisGains(1.0, 4.0, 2.0, 0.0))
    roll_p: float = 6.5
    pitch_p: float = 6.5
    yaw_p: float = 2.8
    tilt_max_deg: float = 45.0

    def validate(self, key: str) -> None:
        self.xy.validate(f"{key}.xy")
        self.z.validate(f"{key}.z")
        _check_gains(self, key, ("roll_p", "pitch_p", "yaw_p"))
        ensure(0 < self.tilt_max_deg < 90, f"{key}.tilt_max_deg", "an angle in (0, 90) deg",
               self.tilt_max_deg)

    @property
    def tilt_max_rad(self) -> float:
        return math.radians(self.tilt_max_deg)


#: The controllers ``controller.kind`` names: the hybrid law and the baselines.
CONTROLLER_KINDS = ("hybrid", "geometric", "cascade", "discontinuous")
#: The baselines that command body rates only (no torque for the torque-input plant).
RATE_ONLY_KINDS = ("geometric", "cascade")


#: Highest control rate [Hz] accepted. The loop is driven by mocap frames and runs the controller
#: between them on prediction; on a 2-core machine flying the SITL vehicle it kept 100 Hz (99.6
#: steps/s), but only 177 steps/s when asked for 200 Hz and 282 for 500 Hz: a rate above this
#: would be a promise the loop does not keep (10 kHz was accepted and ran at ~107 Hz).
MAX_CONTROL_RATE_HZ = 100.0
#: The farthest [m] a floor may be from the mocap's origin vertically (``flight.floor_z_m``'s
#: bound): a vehicle at rest seen farther is not on the floor, or its frame is wrong.
FLOOR_Z_MAX_M = 0.5


@dataclass(frozen=True)
class ControllerConfig:
    """How the controller runs: which law, level, rate, initial logic variable, compensation.

    ``kind``: ``hybrid`` (the paper's law), or a baseline: ``geometric`` (Lee, Leok, McClamroch
    2010), ``cascade`` (PX4-style), ``discontinuous`` (the hybrid law with h = sign(eta1), no
    hysteresis). ``level``, ``h0`` and the hybrid gains apply to ``hybrid`` and
    ``discontinuous``."""

    kind: str = "hybrid"
    level: str = "full"
    rate_hz: float = 50.0
    h0: int = 1
    #: Bound on |b|_inf [m/s^2] assumed for the feasibility check (Assumption 1, eq. 7).
    disturbance_bound_m_s2: float = 0.5
    #: Predict the measured state forward over the known mocap latency.
    compensate_latency: bool = True
    #: Invert the identified first-order thrust response (T_cmd = T + T'/lam). The full level
    #: inverts the rate response by design; off for plants without lag.
    compensate_lag: bool = True
    #: Where the controller takes the body rate from: ``model`` (the identified actuator
    #: response driven by the commands sent) or ``telemetry`` (the vehicle's gyros).
    rate_source: str = "model"

    def validate(self, key: str) -> None:
        ensure(self.kind in CONTROLLER_KINDS, f"{key}.kind",
               "'hybrid', 'geometric', 'cascade' or 'discontinuous'", self.kind)
        ensure(self.level in ("kinematic", "full"), f"{key}.level", "'kinematic' or 'full'",
               self.level)
        ensure(0 < self.rate_hz <= MAX_CONTROL_RATE_HZ, f"{key}.rate_hz",
               f"a rate in (0, {MAX_CONTROL_RATE_HZ:g}] Hz (what the control loop keeps)",
               self.rate_hz)
        ensure(self.h0 in (-1, 1), f"{key}.h0", "+1 or -1", self.h0)
        ensure(self.disturbance_bound_m_s2 >= 0, f"{key}.disturbance_bound_m_s2",
               "a bound >= 0 m/s^2", self.disturbance_bound_m_s2)
        ensure(self.rate_source in ("model", "telemetry"), f"{key}.rate_source",
               "'model' or 'telemetry'", self.rate_source)


@dataclass(frozen=True)
class TrajectoryConfig:
    """The reference. ``kind``: ``circle`` (eq. 57), ``hover`` or ``figure8``.

    Circle: p_d = c + [a sin(2 pi nu0 t), a cos(2 pi nu0 t), -h0]. Figure-eight:
    p_d = c + [a sin(w t), (a/2) sin(2 w t), -h0], w = 2 pi nu0. Hover: p_d = c + [0, 0, -h0].
    ``start_s`` shifts the trajectory's own clock. A takeoff blend of ``takeoff_s`` seconds joins
    the vehicle's start position to the trajectory, a landing of ``landing_s`` seconds starting at
    ``land_at_s`` brings it down to the floor under where it is; both are C4.
    R_d = Rz(yaw_deg + yaw_rate_deg_s t).
    """

    kind: str = "circle"
    radius_m: float = 1.0
    frequency_hz: float = 1.0 / (2.0 * math.pi)
    altitude_m: float = 1.0
    center_m: tuple[float, float] = (0.0, 0.0)
    start_s: float = 0.0
    takeoff_s: float = 0.0
    land_at_s: float | None = None
    landing_s: float = 5.0
    yaw_deg: float = 0.0
    yaw_rate_deg_s: float = 0.0

    def validate(self, key: str) -> None:
        ensure(self.kind in ("circle", "hover", "figure8"), f"{key}.kind",
               "'circle', 'hover' or 'figure8'", self.kind)
        ensure(self.radius_m >= 0, f"{key}.radius_m", "a radius >= 0 m", self.radius_m)
        ensure(self.frequency_hz >= 0, f"{key}.frequency_hz", "a frequency >= 0 Hz",
               self.frequency_hz)
        ensure(self.takeoff_s >= 0, f"{key}.takeoff_s", "a duration >= 0 s", self.takeoff_s)
        ensure(self.landing_s > 0, f"{key}.landing_s", "a duration > 0 s", self.landing_s)
        ensure(self.land_at_s is None or self.land_at_s >= 0, f"{key}.land_at_s",
               "null or a time >= 0 s", self.land_at_s)

    @property
    def yaw_rad(self) -> float:
        return math.radians(self.yaw_deg)

    @property
    def yaw_rate_rad_s(self) -> float:
        return math.radians(self.yaw_rate_deg_s)


@dataclass(frozen=True)
class DisturbanceStep:
    """From ``t_s`` on, the plant's constant disturbance L b becomes ``accel_m_s2`` (NED)."""

    t_s: float = 0.0
    accel_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def validate(self, key: str) -> None:
        ensure(self.t_s >= 0, f"{key}.t_s", "a time >= 0 s", self.t_s)


@dataclass(frozen=True)
class TelemetryConfig:
    """Rates [Hz] of the vehicle's telemetry streams (0 turns a stream off). HEARTBEAT is always
    1 Hz, as PX4's. A ground station may change them with MAV_CMD_SET_MESSAGE_INTERVAL."""

    sys_status_hz: float = 1.0
    extended_sys_state_hz: float = 2.0
    attitude_hz: float = 50.0
    attitude_quaternion_hz: float = 50.0
    local_position_ned_hz: float = 30.0
    attitude_target_hz: float = 10.0

    def validate(self, key: str) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            ensure(0 <= value <= 500, f"{key}.{f.name}", "a rate in [0, 500] Hz", value)


@dataclass(frozen=True)
class LinkFaultConfig:
    """Faults injected on the MAVLink link. Uplink: ground station -> vehicle; downlink: vehicle ->
    ground station. Each datagram is lost with the given probability, else delivered after the
    extra latency [s]. ``outages_s``: ``[start, end]`` windows [s, vehicle time] in which both
    directions lose everything (a radio out of range); ``uplink_outages_s``: windows in which the
    vehicle hears nothing from its ground station while it still hears the vehicle (a station
    gone silent: stalled, or its sender dead). The mocap endpoint is not affected (its latency is
    ``mocap.latency_s``)."""

    uplink_loss: float = 0.0
    downlink_loss: float = 0.0
    uplink_latency_s: float = 0.0
    downlink_latency_s: float = 0.0
    outages_s: tuple[tuple[float, float], ...] = ()
    uplink_outages_s: tuple[tuple[float, float], ...] = ()
    seed: int = 0

    def validate(self, key: str) -> None:
        for name in ("uplink_loss", "downlink_loss"):
            value = getattr(self, name)
            ensure(0 <= value < 1, f"{key}.{name}", "a probability in [0, 1)", value)
        for name in ("uplink_latency_s", "downlink_latency_s"):
            value = getattr(self, name)
            ensure(0 <= value <= 10, f"{key}.{name}", "a latency in [0, 10] s", value)
        for name in ("outages_s", "uplink_outages_s"):
            for i, window in enumerate(getattr(self, name)):
                ensure(len(window) == 2 and 0 <= window[0] < window[1], f"{key}.{name}[{i}]",
                       "a [start, end] pair of times with 0 <= start < end s", window)


@dataclass(frozen=True)
class WindConfig:
    """Wind [m/s, NED]: ``velocity_m_s`` plus gusts, a first-order Gauss-Markov process per axis
    with standard deviation ``gust_m_s`` and correlation time ``gust_time_constant_s``. It pushes
    the vehicle with the acceleration ``drag_per_mass_1_s`` * wind [m/s^2] (linear drag on a
    vehicle at rest; the identified model has no drag of its own motion, and none is added)."""

    velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_m_s: float = 0.0
    gust_time_constant_s: float = 1.0
    drag_per_mass_1_s: float = 0.3
    seed: int = 0

    def validate(self, key: str) -> None:
        ensure(self.gust_m_s >= 0, f"{key}.gust_m_s", "a standard deviation >= 0 m/s",
               self.gust_m_s)
        ensure(self.gust_time_constant_s > 0, f"{key}.gust_time_constant_s",
               "a time constant > 0 s", self.gust_time_constant_s)
        ensure(self.drag_per_mass_1_s >= 0, f"{key}.drag_per_mass_1_s", "a coefficient >= 0 1/s",
               self.drag_per_mass_1_s)

    @property
    def enabled(self) -> bool:
        return self.gust_m_s > 0 or any(w != 0 for w in self.velocity_m_s)


@dataclass(frozen=True)
class RadioConfig:
    """The SiK-class radio pair between ``sitl-plant`` and the ground station when
    ``plant.mavlink_url`` is ``serial:PATH:BAUD`` (see :mod:`sitl_plant.radio`; the serial
    rate is the URL's BAUD). Defaults are SiK's (firmware parameters.c): AIR_SPEED 64 kbps,
    ECC 0, MAVLINK 1 (packets hold whole frames); ``packet_bytes``: the most data of an air
    packet (252 less the 4-byte trailer, tdm.c); ``buffer_bytes``: the radio's serial receive
    buffer (1850 on Si1000 boards, serial.c), past which bytes are dropped. ``latency_s`` and
    ``jitter_s`` [s] stand for what the model does not time one by one (a wait for a transmit
    window, a frequency hop, the radio's processing): assumed, not measured. ``loss``: the
    probability an air packet is lost (per direction; ``seed`` draws it and the jitter).
    """

    air_speed_kbps: float = 64.0
    ecc: bool = False
    packet_bytes: int = 248
    buffer_bytes: int = 1850
    latency_s: float = 0.005
    jitter_s: float = 0.01
    loss: float = 0.0
    seed: int = 0

    def validate(self, key: str) -> None:
        ensure(2 <= self.air_speed_kbps <= 250, f"{key}.air_speed_kbps",
               "a SiK air rate in [2, 250] kbps", self.air_speed_kbps)
        ensure(16 <= self.packet_bytes <= 248, f"{key}.packet_bytes", "a size in [16, 248] bytes",
               self.packet_bytes)
        ensure(self.buffer_bytes >= 280, f"{key}.buffer_bytes",
               "a buffer of at least one MAVLink frame (280 bytes)", self.buffer_bytes)
        for name in ("latency_s", "jitter_s"):
            value = getattr(self, name)
            ensure(0 <= value <= 10, f"{key}.{name}", "a time in [0, 10] s", value)
        ensure(0 <= self.loss < 1, f"{key}.loss", "a probability in [0, 1)", self.loss)


@dataclass(frozen=True)
class BatteryConfig:
    """The SITL vehicle's battery (``gcs_hybrid.sim.battery``; the lockstep simulator has none):
    a 1S LiPo of ``capacity_mah`` [mAh], at ``charge`` (state of charge, 0 empty .. 1 full) at
    the start, with ``internal_resistance_ohm`` [ohm] (cell, wiring, connector). It feeds
    ``idle_current_a`` [A] always and ``hover_current_a`` [A] more to the motors at the thrust
    m g, as (T / m g)^(3/2) at a thrust T. Defaults: the mQX's E-flite 200 mAh 1S pack; the
    currents and resistance are assumed (1.9 A in hover, a sag of 0.29 V), not measured. A low
    battery to provoke: ``plant.battery.charge: 0.05``."""

    capacity_mah: float = 200.0
    charge: float = 1.0
    internal_resistance_ohm: float = 0.15
    idle_current_a: float = 0.1
    hover_current_a: float = 1.8

    def validate(self, key: str) -> None:
        ensure(self.capacity_mah > 0, f"{key}.capacity_mah", "a capacity > 0 mAh",
               self.capacity_mah)
        ensure(0 <= self.charge <= 1, f"{key}.charge", "a state of charge in [0, 1]", self.charge)
        ensure(0 <= self.internal_resistance_ohm <= 1, f"{key}.internal_resistance_ohm",
               "a resistance in [0, 1] ohm", self.internal_resistance_ohm)
        for name in ("idle_current_a", "hover_current_a"):
            value = getattr(self, name)
            ensure(0 <= value <= 100, f"{key}.{name}", "a current in [0, 100] A", value)


#: Baud rates [bit/s] of the emulated radio's serial side (``plant.mavlink_url``).
RADIO_BAUDS = (1200, 230400)


@dataclass(frozen=True)
class PlantConfig:
    """The simulated vehicle (``sitl_plant``): model, initial state, disturbances.

    ``model``: ``rate`` (the identified mQX: thrust and body-rate commands through first-order
    lags) or ``torque`` (rigid body, eqs. 4a-4d). ``saturate`` / ``lag`` off give the nominal model
    the Lyapunov analysis assumes. ``thrust_efficiency`` < 1 makes less thrust than commanded.
    The initial attitude is ZYX Euler (yaw, pitch, roll) in degrees, FRD body in NED.
    """

    model: str = "rate"
    physics_rate_hz: float = 1000.0
    saturate: bool = True
    lag: bool = True
    floor: bool = True
    thrust_efficiency: float = 1.0
    initial_position_m: tuple[float, float, float] = (0.0, 1.0, -1.0)
    initial_velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_yaw_deg: float = 0.0
    initial_pitch_deg: float = 0.0
    initial_roll_deg: float = 0.0
    initial_rates_deg_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Constant acceleration disturbance L b [m/s^2, NED], L = I.
    disturbance_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    disturbance_steps: tuple[DisturbanceStep, ...] = ()
    # The real-time MAVLink vehicle (``sitl-plant``) only; the lockstep simulator ignores these.
    #: MAVLink endpoint of the vehicle (PX4 SITL's offboard link by default), or
    #: ``serial:PATH:BAUD``: a pseudo-terminal at PATH behind an emulated radio (``radio``).
    mavlink_url: str = "udpout:127.0.0.1:14540"
    #: Where the emulated mocap sends ATT_POS_MOCAP.
    mocap_url: str = "udpout:127.0.0.1:14541"
    system_id: int = 1
    #: MAVLink 2 signing key file (32 bytes or 64 hex characters): when set, the vehicle signs
    #: what it sends and ignores unsigned or wrongly signed input.
    signing_key_file: str | None = None
    #: Datagrams to inject at vehicle times (a bad radio, a hostile peer): a JSON-lines file of
    #: ``{"t": s, "to": "link" | "mocap" | "vehicle", "hex": bytes}`` (:mod:`sitl_plant.injection`).
    inject_file: str | None = None
    #: PX4's COM_OF_LOSS_T: no valid setpoint for this long in OFFBOARD -> AUTO.LAND [s].
    offboard_loss_timeout_s: float = 1.0
    #: PX4's COM_DL_LOSS_T (its default): no ground-station HEARTBEAT for this long -> AUTO.LAND
    #: if armed; a plant started by a ground station (``--exit-when-gcs-gone``) exits when it is
    #: disarmed on the floor and none came for this long, counted from its start if none ever
    #: came (the ground station's first HEARTBEAT comes about 1 s after the plant starts) [s].
    gcs_timeout_s: float = 10.0
    #: PX4's EKF2_NOAID_TOUT: a forwarded mocap position (ODOMETRY, VISION_POSITION_ESTIMATE)
    #: keeps the position estimate valid this long; AUTO.LAND holds position with one [s].
    position_valid_s: float = 5.0
    #: Start at rest on the floor below ``initial_position_m`` (a real vehicle is switched on on
    #: the ground); false: start where ``initial_*`` say.
    start_on_floor: bool = True
    #: Rate [Hz] of the true-state CSV in the log directory.
    state_log_hz: float = 100.0
    #: In simulated time, go straight past physics steps at which nothing is due
    #: (:mod:`sitl_plant.idle_steps`: the same logs, byte for byte); false: run every step.
    pass_idle_steps: bool = True
    telemetry: TelemetryConfig = field(default_factory=TelemetryConfig)
    link: LinkFaultConfig = field(default_factory=LinkFaultConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    radio: RadioConfig = field(default_factory=RadioConfig)
    battery: BatteryConfig = field(default_factory=BatteryConfig)

    def mavlink_endpoint(self, key: str = "plant") -> Endpoint:
        """The parsed ``mavlink_url``: UDP, or serial at a SiK radio's baud rate (ConfigError
        naming ``{key}.mavlink_url``)."""
        return parse_endpoint(self.mavlink_url, f"{key}.mavlink_url",
                              (Kind.UDPOUT, Kind.UDPIN, Kind.SERIAL), RADIO_BAUDS)

    def mocap_endpoint(self, key: str = "plant") -> Endpoint:
        """The parsed ``mocap_url`` (ConfigError naming ``{key}.mocap_url``)."""
        return parse_endpoint(self.mocap_url, f"{key}.mocap_url", (Kind.UDPOUT, Kind.UDPIN))

    def validate(self, key: str) -> None:
        ensure(self.model in ("rate", "torque"), f"{key}.model", "'rate' or 'torque'", self.model)
        self.mavlink_endpoint(key)
        self.mocap_endpoint(key)
        ensure(1 <= self.system_id <= 255, f"{key}.system_id", "an id in [1, 255]",
               self.system_id)
        ensure(self.offboard_loss_timeout_s > 0, f"{key}.offboard_loss_timeout_s",
               "a timeout > 0 s", self.offboard_loss_timeout_s)
        ensure(self.gcs_timeout_s > 0, f"{key}.gcs_timeout_s", "a timeout > 0 s",
               self.gcs_timeout_s)
        ensure(self.position_valid_s > 0, f"{key}.position_valid_s", "a time > 0 s",
               self.position_valid_s)
        ensure(self.physics_rate_hz > 0, f"{key}.physics_rate_hz", "a rate > 0 Hz",
               self.physics_rate_hz)
        ensure(0 < self.state_log_hz <= self.physics_rate_hz, f"{key}.state_log_hz",
               f"a rate in (0, physics_rate_hz={self.physics_rate_hz}] Hz", self.state_log_hz)
        self.telemetry.validate(f"{key}.telemetry")
        self.link.validate(f"{key}.link")
        self.wind.validate(f"{key}.wind")
        self.radio.validate(f"{key}.radio")
        self.battery.validate(f"{key}.battery")
        ensure(0 < self.thrust_efficiency <= 2, f"{key}.thrust_efficiency", "a factor in (0, 2]",
               self.thrust_efficiency)
        for i, step in enumerate(self.disturbance_steps):
            step.validate(f"{key}.disturbance_steps[{i}]")


@dataclass(frozen=True)
class MocapConfig:
    """Emulated motion capture: rate, noise, latency, dropouts (random and scheduled), freezes
    (``freezes_s``: ``[start, end]`` windows [s] in which the tracker repeats its last pose, noise
    and all, with its stamps advancing: a frozen tracking solution)."""

    rate_hz: float = 100.0
    position_noise_m: float = 0.0005
    attitude_noise_deg: float = 0.2
    latency_s: float = 0.02
    dropout_probability: float = 0.0
    dropouts_s: tuple[tuple[float, float], ...] = ()
    freezes_s: tuple[tuple[float, float], ...] = ()
    seed: int = 0
    #: Frame of the ATT_POS_MOCAP stream (``sitl-plant``), a ``mocap_input.frame`` convention:
    #: ``ned`` (NED world, FRD body), ``zup`` (as a Vicon gives: x north, y west, z up; body x
    #: forward, y left, z up) or ``yup`` (OptiTrack Motive's default).
    output_frame: str = "ned"
    #: Height [m] of the point the mocap reports (a rigid body's pivot) above the vehicle's
    #: centre, along the body's up axis (FRD -z): the vehicle resting on the floor (its centre at
    #: z = 0) is seen at z = -pivot_height_m, the ``flight.floor_z_m`` to set.
    pivot_height_m: float = 0.0

    def validate(self, key: str) -> None:
        ensure(0 <= self.pivot_height_m <= FLOOR_Z_MAX_M, f"{key}.pivot_height_m",
               f"a height in [0, {FLOOR_Z_MAX_M:g}] m",
               self.pivot_height_m)
        ensure(self.output_frame in _MOCAP_FRAMES, f"{key}.output_frame", "'ned', 'zup' or 'yup'",
               self.output_frame)
        ensure(0 < self.rate_hz <= 1000, f"{key}.rate_hz", "a rate in (0, 1000] Hz", self.rate_hz)
        ensure(self.position_noise_m >= 0, f"{key}.position_noise_m", "a noise >= 0 m",
               self.position_noise_m)
        ensure(self.attitude_noise_deg >= 0, f"{key}.attitude_noise_deg", "a noise >= 0 deg",
               self.attitude_noise_deg)
        ensure(self.latency_s >= 0, f"{key}.latency_s", "a latency >= 0 s", self.latency_s)
        ensure(0 <= self.dropout_probability < 1, f"{key}.dropout_probability",
               "a probability in [0, 1)", self.dropout_probability)
        for name in ("dropouts_s", "freezes_s"):
            for i, window in enumerate(getattr(self, name)):
                ensure(len(window) == 2 and window[0] < window[1], f"{key}.{name}[{i}]",
                       "a [start, end] pair with start < end", window)

    @property
    def attitude_noise_rad(self) -> float:
        return math.radians(self.attitude_noise_deg)


@dataclass(frozen=True)
class EstimatorConfig:
    """Velocity from mocap: a constant-acceleration Kalman filter (white-jerk process noise).

    ``jerk_psd`` [(m/s^3)^2/Hz] sets the filter's bandwidth against the 0.5 mm mocap noise. The
    full level differentiates the velocity estimate twice (through mu and the desired attitude),
    so a wide filter turns noise into rate-command chatter. Lockstep, paper experiment, RMS error
    after 10 s: 5.2 mm at 400, 2.4 mm at 30, 2.0 mm at 10; on the faster figure-eight 5.2, 3.5
    and 4.1 mm (a narrow filter lags its jerk). 30 is the better of the two across the scenarios.

    A flight rejects a mocap frame farther than ``gate_m + gate_sigmas * sigma_p`` from the
    filter's prediction to its capture time (``prediction_mismatch``), sigma_p the predicted
    position deviation over the time the frames went missing (0.6 mm at 100 Hz, 87 mm after a
    0.31 s dropout). Measured in the paper's SITL flight (0.5 mm mocap noise): at most 3.5 mm
    every 10 ms, 45 mm after the 0.3 s dropout; the defaults allow 32 mm and 29 cm there, so a
    10 cm step is caught.
    """

    jerk_psd: float = 30.0
    position_noise_m: float = 0.0005
    gate_m: float = 0.03
    gate_sigmas: float = 3.0

    def validate(self, key: str) -> None:
        ensure(self.jerk_psd > 0, f"{key}.jerk_psd", "a spectral density > 0 (m/s^3)^2/Hz",
               self.jerk_psd)
        ensure(self.position_noise_m > 0, f"{key}.position_noise_m", "a noise > 0 m",
               self.position_noise_m)
        ensure(self.gate_m > 0, f"{key}.gate_m", "a distance > 0 m", self.gate_m)
        ensure(self.gate_sigmas >= 0, f"{key}.gate_sigmas", "a number >= 0", self.gate_sigmas)


_MOCAP_FRAMES = ("ned", "zup", "yup")


@dataclass(frozen=True)
class LinkConfig:
    """The ground station's MAVLink link to the vehicle.

    ``url``: ``udpin:HOST:PORT`` (listen; PX4 SITL's offboard link is ``udpin:0.0.0.0:14540``),
    ``udpout:HOST:PORT``, ``tcp:HOST:PORT`` or ``serial:PATH:BAUD`` (a radio). ``autopilot``:
    ``px4`` (OFFBOARD) or ``ardupilot`` (GUIDED_NOGPS). ``radio_baud`` > 0 turns on the link
    budget check for a radio of that rate (a serial URL's baud is used when this is 0).
    ``forward_mocap``: ``none``, ``odometry`` or ``vision_position_estimate`` (for onboard
    estimators; PX4 EKF2 does not fuse ATT_POS_MOCAP). ``max_rtt_s``: the longest median
    TIMESYNC round trip the GO / NO-GO checks accept.

    ``offboard_loss_timeout_s`` [s]: set on the vehicle before arming (PX4's COM_OF_LOSS_T,
    ArduPilot's GUID_TIMEOUT; null: the vehicle's own value is left as it is): how long the
    vehicle holds the last setpoint it received before its own failsafe takes over. In a link
    outage that setpoint is a body-rate command held open loop (the ground station cannot send
    then), so it tilts the vehicle by about that rate times this time (PX4's default, 1 s, was
    56.6 deg in the takeoff's turn); 0.6 s outlasts the ground station's stalls it is to fly
    through (0.45 s, issue 19) and outages up to 0.5 s. ``relock_unsigned``: on ``udpin``, let
    another address become the vehicle once the one heard first has been silent for
    ``link_timeout_s`` without signing (off: only a signed link re-locks, see
    :mod:`gcs_hybrid.mavlink.transport`).
    """

    url: str = "udpin:127.0.0.1:14540"
    source_system: int = 255
    source_component: int = 190
    target_system: int = 1
    target_component: int = 1
    autopilot: str = "px4"
    heartbeat_hz: float = 1.0
    connect_timeout_s: float = 10.0
    command_timeout_s: float = 1.0
    command_retries: int = 3
    setpoint_stream_s: float = 1.2
    radio_baud: int = 0
    budget_margin: float = 0.5
    signing_key_file: str | None = None
    forward_mocap: str = "none"
    link_timeout_s: float = 1.0
    max_rtt_s: float = 0.5
    offboard_loss_timeout_s: float | None = 0.6
    relock_unsigned: bool = False

    def endpoint(self, key: str = "link") -> Endpoint:
        """The parsed ``url`` (ConfigError naming ``{key}.url``)."""
        return parse_endpoint(self.url, f"{key}.url", (Kind.UDPIN, Kind.UDPOUT, Kind.TCP,
                                                       Kind.SERIAL))

    def validate(self, key: str) -> None:
        self.endpoint(key)
        for name in ("source_system", "target_system"):
            value = getattr(self, name)
            ensure(1 <= value <= 255, f"{key}.{name}", "a system id in 1..255", value)
        for name in ("source_component", "target_component"):
            value = getattr(self, name)
            ensure(0 <= value <= 255, f"{key}.{name}", "a component id in 0..255", value)
        ensure(self.autopilot in ("px4", "ardupilot"), f"{key}.autopilot", "'px4' or 'ardupilot'",
               self.autopilot)
        for name in ("heartbeat_hz", "connect_timeout_s", "command_timeout_s",
                     "setpoint_stream_s", "link_timeout_s", "max_rtt_s"):
            value = getattr(self, name)
            ensure(value > 0, f"{key}.{name}", "a value > 0", value)
        ensure(self.command_retries >= 1, f"{key}.command_retries", "at least 1",
               self.command_retries)
        ensure(self.radio_baud >= 0, f"{key}.radio_baud", "a baud rate >= 0 (0: no radio)",
               self.radio_baud)
        ensure(0 < self.budget_margin <= 1, f"{key}.budget_margin",
               "the usable share of the radio's capacity, in (0, 1]", self.budget_margin)
        ensure(self.forward_mocap in ("none", "odometry", "vision_position_estimate"),
               f"{key}.forward_mocap", "'none', 'odometry' or 'vision_position_estimate'",
               self.forward_mocap)
        ensure(self.offboard_loss_timeout_s is None or self.offboard_loss_timeout_s > 0,
               f"{key}.offboard_loss_timeout_s", "a time > 0 s, or null (the vehicle's own)",
               self.offboard_loss_timeout_s)


@dataclass(frozen=True)
class MocapInputConfig:
    """Where the ground station takes the pose from, and how to read it.

    ``source``: ``mavlink`` (ATT_POS_MOCAP or ODOMETRY arriving on ``url``: what the SITL plant and
    mocap bridges send) or ``motioncapture`` (libmotioncapture: ``backend`` vicon, optitrack,
    qualisys, vrpn or mock, at ``hostname``, rigid body ``rigid_body``). ``frame``: the mocap
    system's world/body convention, converted once to NED/FRD: ``ned``, ``zup`` (x north, y west,
    z up; body x forward, y left, z up) or ``yup`` (x north, y up, z east; body x forward, y up,
    z right). ``time_base``: ``vehicle`` (the message's time stamp is the capture time on the
    vehicle's clock, mapped with TIMESYNC) or ``receive`` (capture = receive time - latency_s).
    ``motioncapture`` gives no capture time stamp and needs ``receive``. Frames moving faster than
    ``max_speed_m_s`` from the last good one are rejected. ``timeout_s``: the longest wait for a
    frame before it is counted as a timeout, and the gap after which the pose gate re-anchors;
    ``connect_timeout_s``: the longest wait for the ``motioncapture`` backend to connect.

    The pose gate also checks the stamp against the receive time: a capture more than
    ``stamp_tolerance_s`` after its receive time, or more than ``max_latency_s`` before it, is
    rejected (``stamp_future``, ``stamp_stale``). Only the configured sender is heard
    (``mavlink``): ``source_hosts``, the IP addresses the datagrams may come from (the SITL plant
    sends from 127.0.0.1), and ``system_id``, the MAVLink system id of the pose messages (null:
    ``link.target_system``, the vehicle, which is what the SITL plant and PX4's mocap bridges
    use). A ``motioncapture`` source takes only the rigid body ``rigid_body``.
    """

    source: str = "mavlink"
    url: str = "udpin:127.0.0.1:14541"
    frame: str = "ned"
    time_base: str = "vehicle"
    latency_s: float = 0.0
    backend: str = "vicon"
    hostname: str = "127.0.0.1"
    rigid_body: str = "mqx"
    max_speed_m_s: float = 10.0
    timeout_s: float = 0.5
    connect_timeout_s: float = 5.0
    max_latency_s: float = 0.25
    stamp_tolerance_s: float = 0.02
    source_hosts: tuple[str, ...] = ("127.0.0.1",)
    system_id: int | None = None

    def endpoint(self, key: str = "mocap_input") -> Endpoint:
        """The parsed ``url``: ``udpin`` only (ConfigError naming ``{key}.url``)."""
        return parse_endpoint(self.url, f"{key}.url", (Kind.UDPIN,))

    def validate(self, key: str) -> None:
        ensure(self.source in ("mavlink", "motioncapture"), f"{key}.source",
               "'mavlink' or 'motioncapture'", self.source)
        ensure(self.frame in _MOCAP_FRAMES, f"{key}.frame", "'ned', 'zup' or 'yup'", self.frame)
        ensure(self.time_base in ("vehicle", "receive"), f"{key}.time_base",
               "'vehicle' or 'receive'", self.time_base)
        ensure(self.latency_s >= 0, f"{key}.latency_s", "a latency >= 0 s", self.latency_s)
        ensure(self.max_speed_m_s > 0, f"{key}.max_speed_m_s", "a speed > 0 m/s",
               self.max_speed_m_s)
        ensure(self.timeout_s > 0, f"{key}.timeout_s", "a timeout > 0 s", self.timeout_s)
        ensure(self.connect_timeout_s > 0, f"{key}.connect_timeout_s", "a timeout > 0 s",
               self.connect_timeout_s)
        ensure(self.source != "motioncapture" or self.time_base == "receive", f"{key}.time_base",
               "'receive' with source motioncapture (it gives no capture time stamp)",
               self.time_base)
        ensure(self.max_latency_s >= self.latency_s and self.max_latency_s > 0,
               f"{key}.max_latency_s", f"a latency > 0 s and >= latency_s={self.latency_s:g}",
               self.max_latency_s)
        ensure(self.stamp_tolerance_s >= 0, f"{key}.stamp_tolerance_s", "a tolerance >= 0 s",
               self.stamp_tolerance_s)
        ensure(len(self.source_hosts) > 0 and all(map(self._is_ip, self.source_hosts)),
               f"{key}.source_hosts", "a list of IP addresses", list(self.source_hosts))
        ensure(self.system_id is None or 1 <= self.system_id <= 255, f"{key}.system_id",
               "null (the link's target system) or a system id in 1..255", self.system_id)

    @staticmethod
    def _is_ip(text: str) -> bool:
        try:
            ipaddress.ip_address(text)
        except ValueError:
            return False
        return True


@dataclass(frozen=True)
class FlightConfig:
    """A flight: how long the trajectory is flown, the geofence (NED box [m]), failsafe timings.

    The flight takes off along the trajectory's takeoff blend (``trajectory.takeoff_s``) from where
    the vehicle is, flies ``duration_s`` of the trajectory, then lands (``trajectory.landing_s``)
    and disarms. ``mocap_timeout_s``: after that long without a valid frame the loop stops flying
    on prediction and lands. ``min_battery_v`` [V]: the lowest battery voltage under load
    (SYS_STATUS.voltage_battery) to take off with and to fly on: below it in flight, reported so
    for ``gcs_hybrid.flight.failsafes.LOW_BATTERY_S``, a controlled landing (``low_battery``).
    The default, 3.3 V, is for the mQX's 1S LiPo (its hover voltage at about 5 % charge); a
    pack of n cells needs n times a cell's limit. There is no "off": a vehicle that reports no
    voltage (UINT16_MAX) has no battery failsafe in flight. Before arming the battery is at rest:
    the GO / NO-GO check asks ``min_battery_v + battery_sag_v`` of it, ``battery_sag_v`` [V]
    the drop expected under the hover load with a margin (the SITL mQX's assumed 1.9 A through
    0.15 ohm is 0.29 V; 0.4 V keeps a flight from starting at the failsafe's edge).

    The GO / NO-GO checks (:mod:`gcs_hybrid.preflight`) observe the vehicle and the mocap for
    ``preflight_s`` after the first HEARTBEAT before arming, ``dry_run_s`` in a ``--dry-run``
    (long enough to watch its status line, and to turn the vehicle by hand), and then for at
    most ``preflight_wait_s`` more while a stream the checks judge is still missing (a
    SYS_STATUS, TIMESYNC answers, mocap frames): a lossy radio loses the 1 Hz SYS_STATUS of a
    1 s window one time in ten at 30 % loss, and one in 10^5 over 10 s more. A vehicle at
    rest whose mocap attitude is tilted more than ``max_rest_tilt_deg`` is NO-GO, as is a mocap
    attitude farther than ``attitude_tolerance_deg`` from the vehicle's own ATTITUDE: in the
    vertical always, in heading too with ``compare_heading`` (false for a vehicle whose heading
    is its magnetometer's, not aligned with the mocap's north).

    ``floor_z_m`` [m, NED z]: where the mocap sees the vehicle resting on the floor (the rigid
    body's pivot, the point it reports, above the floor makes it negative: -0.05 for a pivot 5 cm
    up). Every landing ends there, and its touchdown starts within 5 cm of it
    (:mod:`gcs_hybrid.flight.touchdown`); the GO / NO-GO row ``on_floor`` asks the vehicle at
    rest to be within ``gcs_hybrid.preflight.flight_checks.FLOOR_TOLERANCE_M`` of it.
    """

    duration_s: float = 60.0
    geofence_min_m: tuple[float, float, float] = (-4.0, -4.0, -3.0)
    geofence_max_m: tuple[float, float, float] = (4.0, 4.0, 0.5)
    mocap_timeout_s: float = 0.5
    wait_mocap_s: float = 5.0
    status_hz: float = 2.0
    min_battery_v: float = 3.3
    battery_sag_v: float = 0.4
    preflight_s: float = 1.0
    dry_run_s: float = 3.0
    preflight_wait_s: float = 10.0
    max_rest_tilt_deg: float = 20.0
    attitude_tolerance_deg: float = 5.0
    compare_heading: bool = True
    floor_z_m: float = 0.0

    def validate(self, key: str) -> None:
        ensure(self.duration_s > 0, f"{key}.duration_s", "a duration > 0 s", self.duration_s)
        ensure(-FLOOR_Z_MAX_M <= self.floor_z_m <= FLOOR_Z_MAX_M, f"{key}.floor_z_m",
               f"a height in [-{FLOOR_Z_MAX_M:g}, {FLOOR_Z_MAX_M:g}] m (NED z of the vehicle at "
               f"rest on the floor)",
               self.floor_z_m)
        ensure(self.min_battery_v > 0, f"{key}.min_battery_v", "a voltage > 0 V",
               self.min_battery_v)
        ensure(self.battery_sag_v >= 0, f"{key}.battery_sag_v", "a voltage >= 0 V",
               self.battery_sag_v)
        ensure(all(a < b for a, b in zip(self.geofence_min_m, self.geofence_max_m, strict=True)),
               f"{key}.geofence_max_m", "a box with geofence_min_m < geofence_max_m on each axis",
               self.geofence_max_m)
        ensure(self.mocap_timeout_s > 0, f"{key}.mocap_timeout_s", "a timeout > 0 s",
               self.mocap_timeout_s)
        ensure(self.wait_mocap_s > 0, f"{key}.wait_mocap_s", "a timeout > 0 s", self.wait_mocap_s)
        ensure(0 < self.status_hz <= 10, f"{key}.status_hz", "a rate in (0, 10] Hz",
               self.status_hz)
        for name in ("preflight_s", "dry_run_s", "preflight_wait_s"):
            value = getattr(self, name)
            ensure(0 < value <= 60, f"{key}.{name}", "a time in (0, 60] s", value)
        for name in ("max_rest_tilt_deg", "attitude_tolerance_deg"):
            value = getattr(self, name)
            ensure(0 < value < 180, f"{key}.{name}", "an angle in (0, 180) deg", value)

    @property
    def max_rest_tilt_rad(self) -> float:
        return math.radians(self.max_rest_tilt_deg)

    @property
    def attitude_tolerance_rad(self) -> float:
        return math.radians(self.attitude_tolerance_deg)


@dataclass(frozen=True)
class SimConfig:
    """Lockstep simulation: duration and where the run directory goes."""

    duration_s: float = 60.0
    logs_dir: str = "logs"
    name: str = "run"
    #: What the controller sees: ``mocap`` (emulated frames, Kalman filter, prediction) or
    #: ``truth`` (the plant's exact state, for studies of the control law alone).
    state_source: str = "mocap"
    #: How long [s] the vehicle rests at its initial pose before t = 0, as a flight's vehicle
    #: waits on the floor for its takeoff: its mocap frames (captured on the grid from
    #: -rest_s) fused by the filter, the controller's first step at t = 0 on the newest frame
    #: received by then (rest_s >= mocap.latency_s). 0: the vehicle appears at t = 0, its first
    #: step on its first frame received.
    rest_s: float = 0.0

    def validate(self, key: str) -> None:
        ensure(self.duration_s > 0, f"{key}.duration_s", "a duration > 0 s", self.duration_s)
        ensure(0 <= self.rest_s < math.inf, f"{key}.rest_s", "a time >= 0 s", self.rest_s)
        ensure(self.state_source in ("mocap", "truth"), f"{key}.state_source",
               "'mocap' or 'truth'", self.state_source)


@dataclass(frozen=True)
class Config:
    """The whole configuration. Sections as in ``config/*.yaml``."""

    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    gains: GainsConfig = field(default_factory=GainsConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    geometric: GeometricGainsConfig = field(default_factory=GeometricGainsConfig)
    cascade: CascadeGainsConfig = field(default_factory=CascadeGainsConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    mocap: MocapConfig = field(default_factory=MocapConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    link: LinkConfig = field(default_factory=LinkConfig)
    mocap_input: MocapInputConfig = field(default_factory=MocapInputConfig)
    flight: FlightConfig = field(default_factory=FlightConfig)

    def validate(self, key: str = "") -> None:
        for f in dataclasses.fields(self):
            getattr(self, f.name).validate(f.name)
        ensure(self.plant.model == "rate" or self.controller.level == "full", "plant.model",
               "'rate' unless controller.level is 'full' (only the full level gives a torque)",
               self.plant.model)
        ensure(self.plant.model == "rate" or self.controller.kind not in RATE_ONLY_KINDS,
               "plant.model", f"'rate' for controller.kind {self.controller.kind!r} (it "
               "commands body rates, no torque)", self.plant.model)
        ensure(self.sim.rest_s == 0 or not (any(self.plant.initial_velocity_m_s)
                                            or any(self.plant.initial_rates_deg_s)),
               "sim.rest_s", "0 for a vehicle that starts moving (plant.initial_velocity_m_s or "
               "initial_rates_deg_s not 0)", self.sim.rest_s)
        if self.mocap_input.source == "mavlink":  # the url is read by that source only
            self.mocap_input.endpoint()

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (lists for tuples), loadable again by :func:`config_from_dict`."""
        return _to_plain(dataclasses.asdict(self))

    def replace(self, overrides: Mapping[str, Any]) -> Config:
        """A new, validated config with dotted-key overrides applied."""
        return config_from_dict(self.to_dict(), overrides)


def _to_plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_plain(v) for v in obj]
    return obj


def _convert(value: Any, hint: Any, key: str) -> Any:
    """Convert a YAML value to the annotated type, or raise ConfigError naming the key."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(value, inner, key)
    if dataclasses.is_dataclass(hint):
        ensure(isinstance(value, Mapping), key, "a mapping", value)
        return _build(hint, value, key)
    if origin is tuple:
        ensure(isinstance(value, (list, tuple)), key, "a list", value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
        ensure(len(value) == len(args), key, f"a list of {len(args)} values", value)
        pairs = zip(value, args, strict=True)
        return tuple(_convert(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(pairs))
    if hint is bool:
        ensure(isinstance(value, bool), key, "true or false", value)
        return value
    if hint is int:
        ensure(isinstance(value, int) and not isinstance(value, bool), key, "an integer", value)
        return value
    if hint is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        ensure(ok and math.isfinite(value), key, "a finite number", value)
        return float(value)
    if hint is str:
        ensure(isinstance(value, str), key, "a string", value)
        return value
    raise TypeError(f"unsupported config type {hint!r} for {key}")


@functools.cache
def _layout(cls: type) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """A config dataclass's field types by field name, and each sub-section field's own defaults
    as a plain mapping (read only). Cached: resolving the hints was most of a build's cost."""
    fields = dataclasses.fields(cls)
    all_hints = typing.get_type_hints(cls)
    hints = {f.name: all_hints[f.name] for f in fields}
    sections = {f.name: dataclasses.asdict(f.default_factory()) for f in fields
                if f.default_factory is not dataclasses.MISSING
                and dataclasses.is_dataclass(hints[f.name])}
    return hints, sections


def _build(cls: type, data: Mapping[str, Any], prefix: str) -> Any:
    hints, sections = _layout(cls)
    for name in data:
        if name not in hints:
            where = f"{prefix}.{name}" if prefix else str(name)
            raise ConfigError(f"{where}: unknown key (expected one of: {', '.join(sorted(hints))})")
    kwargs = {}
    for name, value in data.items():
        if name in sections and isinstance(value, Mapping):
            # A section given in part keeps its field's own defaults for the rest (the cascade's
            # xy and z loops default differently).
            value = {**sections[name], **value}
        kwargs[name] = _convert(value, hints[name], f"{prefix}.{name}" if prefix else name)
    return cls(**kwargs)


def _set_dotted(tree: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = tree
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"{dotted}: '{part}' is not a section")
        node = child
    node[parts[-1]] = value


def config_from_dict(data: Mapping[str, Any] | None,
                     overrides: Mapping[str, Any] | None = None) -> Config:
    """Build and validate a :class:`Config` from a plain mapping plus dotted-key overrides."""
    tree: dict[str, Any] = _to_plain(dict(data or {}))
    for dotted, value in (overrides or {}).items():
        _set_dotted(tree, dotted, value)
    cfg = _build(Config, tree, "")
    cfg.validate()
    return cfg


def load_config(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Config:
    """Read a YAML config. A top-level ``include: other.yaml`` (relative path) is read first and
    this file's keys override it, section by section."""
    data = read_yaml(Path(path), ())
    try:
        return config_from_dict(data, overrides)
    except RecursionError:  # a YAML alias that contains itself: `a: &x [*x]`
        raise ConfigError(f"{path}: expected plain values, got a recursive YAML alias") from None


def read_yaml(path: Path, including: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The mapping in ``path`` merged over its includes; ``including``: the files that include
    it (an include cycle is an error, not a recursion)."""
    if path.resolve() in including:
        raise ConfigError(f"{path}: included by itself (through {including[-1]})")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: expected UTF-8 text, got byte "
                          f"0x{exc.object[exc.start]:02x} at offset "
                          f"{exc.start}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})".splitlines()[0]) from None
    if not isinstance(data, dict):
        got = "an empty file" if data is None else f"a {type(data).__name__}"
        raise ConfigError(f"{path}: expected a mapping of sections at the top level, got {got}")
    include = data.pop("include", None)
    if include is None:
        return data
    ensure(isinstance(include, str) and bool(include), f"{path}: include",
           "a relative path to a YAML file", include)
    base = read_yaml(path.parent / include, (*including, path.resolve()))
    return _merge(base, data)


def _merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def parse_overrides(pairs: list[str]) -> dict[str, Any]:
    """``["a.b=1", "c.d=[1,2]"]`` -> ``{"a.b": 1, "c.d": [1, 2]}`` (values parsed as YAML)."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set {pair!r}: expected key=value")
        try:
            out[key.strip()] = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ConfigError(f"--set {pair!r}: value is not valid YAML") from None
    return out
