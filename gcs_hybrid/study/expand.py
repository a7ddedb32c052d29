"""A sweep's flights: each one's config overrides, a pure function of (spec, flight index).

Flight i is grid point g = i % grid_size (the last grid key varying fastest) with draw
s = i // grid_size. The value of a random axis in draw s comes from its own generator, seeded
with (spec.seed, s, crc32 of the axis' name): every grid point is flown from the same draws, and
adding an axis leaves the others' values as they were. The overrides are ``set``, then the grid
point, then the draw; replayed alone they are :func:`replay_command`.
"""

from __future__ import annotations

import itertools
import math
import shlex
import zlib
from typing import Any

import numpy as np
import yaml

from gcs_hybrid.config import Config
from gcs_hybrid.errors import ConfigError
from gcs_hybrid.rotations import matrix_to_euler_zyx, random_rotation, rotation_from_vector
from gcs_hybrid.study.spec import EULER_KEYS, AttitudeAxis, Distribution, SweepSpec


def _generator(spec: SweepSpec, draw: int, axis: str) -> np.random.Generator:
    return np.random.default_rng([spec.seed, draw, zlib.crc32(axis.encode())])


def sample(dist: Distribution, rng: np.random.Generator) -> Any:
    """One value of ``dist`` (plain Python: a float, an int, a list or a choice's value)."""
    if dist.kind == "choice":
        return dist.args[int(rng.integers(len(dist.args)))]
    if dist.kind == "ball":
        n = len(dist.center)
        direction = rng.normal(size=n)
        point = direction / np.linalg.norm(direction) * dist.args[0] * rng.uniform() ** (1 / n)
        return [c + float(x) for c, x in zip(dist.center, point, strict=True)]
    low, high = dist.args
    if dist.kind == "integers":
        return int(rng.integers(low, high, endpoint=True))
    if dist.kind == "log_uniform":
        return float(math.exp(rng.uniform(math.log(low), math.log(high))))
    return float(rng.uniform(low, high))


def initial_attitude(axis: AttitudeAxis, rng: np.random.Generator) -> np.ndarray:
    """A rotation body -> NED: uniform on SO(3) (Haar), or about ``axis.axis`` by an angle
    uniform in ``axis.angle_deg``."""
    if axis.axis is None:
        return random_rotation(rng)
    angle = math.radians(rng.uniform(*axis.angle_deg))
    return rotation_from_vector(np.array(axis.axis) * angle)


def grid_point(spec: SweepSpec, g: int) -> dict[str, Any]:
    """The grid's values at point ``g`` (0 <= g < grid_size)."""
    points = itertools.product(*(values for _, values in spec.grid))
    values = next(itertools.islice(points, g, None))
    return {k: v for (k, _), v in zip(spec.grid, values, strict=True)}


def draw(spec: SweepSpec, s: int) -> dict[str, Any]:
    """The random axes' values in draw ``s``, the attitude as its ZYX Euler angles [deg]."""
    out = {k: sample(dist, _generator(spec, s, k)) for k, dist in spec.random}
    if spec.attitude is not None:
        R0 = initial_attitude(spec.attitude, _generator(spec, s, "attitude"))
        out.update(zip(EULER_KEYS, (math.degrees(a) for a in matrix_to_euler_zyx(R0)),
                       strict=True))
    return out


def flight_overrides(spec: SweepSpec, i: int) -> dict[str, Any]:
    """Flight ``i``'s dotted-key overrides of the base scenario (0 <= i < spec.flights)."""
    if not 0 <= i < spec.flights:
        raise IndexError(f"flight {i}: expected an index in [0, {spec.flights})")
    g, s = i % spec.grid_size, i // spec.grid_size
    return {**dict(spec.fixed), **grid_point(spec, g), **draw(spec, s)}


def flight_config(spec: SweepSpec, i: int) -> Config:
    """Flight ``i``'s validated config (a ConfigError names the flight and the key)."""
    try:
        return spec.base_config.replace(flight_overrides(spec, i))
    except ConfigError as exc:
        raise ConfigError(f"flight {i}: {exc}") from None


def check_spec(spec: SweepSpec) -> None:
    """Build the config of every grid point from the first draw (a ConfigError names the
    first flight whose config is not valid)."""
    for g in range(min(spec.grid_size, spec.flights)):
        flight_config(spec, g)


def yaml_value(value: Any) -> str:
    """``value`` as one line of YAML, read back as the same value (``--set k=VALUE``)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1 << 30)
    return text.removesuffix("...\n").strip()


def replay_command(spec: SweepSpec, i: int) -> str:
    """The command that flies flight ``i`` alone (the same config: ``gcs-hybrid sim``)."""
    sets = (shlex.quote(f"{k}={yaml_value(v)}") for k, v in flight_overrides(spec, i).items())
    return " ".join(["gcs-hybrid sim", shlex.quote(spec.base), *(f"--set {s}" for s in sets)])
