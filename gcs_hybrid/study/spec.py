"""A sweep spec: YAML -> a frozen :class:`SweepSpec`, every value checked (a one-line
:class:`~gcs_hybrid.errors.ConfigError` naming the spec key and what was expected).

.. code-block:: yaml

    base: ../scenarios/paper_yaw175_hpos.yaml  # the scenario (relative to this file)
    samples: 40             # random draws; each one is flown at every grid point
    seed: 0                 # draw s of an axis comes from (seed, s, the axis' name)
    chunk_size: 50          # flights per chunk: the unit of work, of results and of resume
    set:                    # config overrides of every flight
      sim.duration_s: 20.0
    grid:                   # every combination of these values (the Cartesian product)
      gains.kw: [20.0, 40.0]
    random:                 # one value per draw, for any config key
      plant.initial_position_m: {ball: 5.0}   # uniform in a ball about the base's value
      plant.initial_velocity_m_s: {ball: 3.0, center: [0.0, 0.0, 0.0]}
      controller.h0: {choice: [-1, 1]}
      gains.kq: {uniform: [2.0, 8.0]}         # also log_uniform: [low, high], low > 0
      mocap.seed: {integers: [0, 1000000]}    # both ends included
    attitude: uniform       # the initial attitude: uniform on SO(3), or a rotation about a
                            # NED axis by an angle uniform in a range:
                            #   {axis: [0, 0, 1], angle_deg: [175.0, 185.0]}

Config keys are checked when the flights are built (:func:`gcs_hybrid.study.expand.check_spec`);
a key may stand in one of ``set``, ``grid`` and ``random`` only, and not beside ``attitude``
when it is one of the three initial Euler angles.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcs_hybrid.config import Config, ensure, load_config, read_yaml
from gcs_hybrid.errors import ConfigError

#: The config keys the ``attitude`` axis sets (ZYX Euler angles [deg]).
EULER_KEYS = ("plant.initial_yaw_deg", "plant.initial_pitch_deg", "plant.initial_roll_deg")
#: Each distribution of ``random``, and what it takes.
DISTRIBUTIONS = {
    "uniform": "[low, high], low <= high",
    "log_uniform": "[low, high], 0 < low <= high",
    "integers": "[low, high] integers, low <= high",
    "choice": "a non-empty list of values",
    "ball": "a radius > 0 (and optionally center: a list of numbers)",
}
_TOP_KEYS = ("base", "samples", "seed", "chunk_size", "set", "grid", "random", "attitude")


@dataclass(frozen=True)
class Distribution:
    """A random axis: ``kind`` (a key of :data:`DISTRIBUTIONS`) and its ``args``: (low, high)
    for uniform, log_uniform and integers; the values for choice; (radius,) for ball, with its
    ``center`` (the base config's value unless the spec gives one)."""

    kind: str
    args: tuple[Any, ...]
    center: tuple[float, ...] = ()


@dataclass(frozen=True)
class AttitudeAxis:
    """The initial attitude: uniform on SO(3) (``axis`` None), or the rotation about the NED
    ``axis`` (a unit vector) by an angle uniform in ``angle_deg`` = (low, high) [deg]."""

    axis: tuple[float, float, float] | None = None
    angle_deg: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the base scenario (its path, for replays, and its config) and the axes.

    Flight i is grid point ``i % grid_size`` with draw ``i // grid_size``: every grid point is
    flown from the same draws, and the first flights cover the grid.
    """

    name: str
    base: str
    base_config: Config
    samples: int = 1
    seed: int = 0
    chunk_size: int = 50
    fixed: tuple[tuple[str, Any], ...] = ()
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    random: tuple[tuple[str, Distribution], ...] = ()
    attitude: AttitudeAxis | None = None

    @property
    def grid_size(self) -> int:
        return math.prod(len(values) for _, values in self.grid)

    @property
    def flights(self) -> int:
        return self.samples * self.grid_size

    def varied_keys(self) -> tuple[str, ...]:
        """The config keys that differ between flights, in the order they are applied."""
        drawn = tuple(k for k, _ in self.random) + (EULER_KEYS if self.attitude else ())
        return tuple(k for k, _ in self.grid) + drawn


def _number(value: Any) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _integer(value: Any, key: str, least: int) -> int:
    ensure(isinstance(value, int) and not isinstance(value, bool) and value >= least, key,
           f"an integer >= {least}", value)
    return value


def _mapping(value: Any, key: str) -> Mapping[str, Any]:
    ensure(isinstance(value, Mapping) and all(isinstance(k, str) and k for k in value), key,
           "a mapping of config keys (section.key)", value)
    return value


def _pair(value: Any, key: str, expected: str, ok: Any) -> tuple[Any, Any]:
    ensure(isinstance(value, list) and len(value) == 2 and ok(*value), key, expected, value)
    return value[0], value[1]


def _base_value(base: Config, dotted: str, key: str) -> Any:
    node: Any = base.to_dict()
    for part in dotted.split("."):
        ensure(isinstance(node, dict) and part in node, key, "a config key (section.key)",
               dotted)
        node = node[part]
    return node


def _distribution(value: Any, key: str, dotted: str, base: Config) -> Distribution:
    kinds = set(value) - {"center"} if isinstance(value, Mapping) else set()
    ensure(len(kinds) == 1 and kinds <= DISTRIBUTIONS.keys()
           and ("center" not in value or kinds == {"ball"}), key,
           "a mapping of one distribution: " + ", ".join(DISTRIBUTIONS), value)
    (kind,) = kinds
    arg, where = value[kind], f"{key}.{kind}"
    if kind == "choice":
        ensure(isinstance(arg, list) and len(arg) > 0, where, DISTRIBUTIONS[kind], arg)
        return Distribution(kind, tuple(arg))
    if kind == "ball":
        ensure(_number(arg) and arg > 0, where, DISTRIBUTIONS[kind], arg)
        center = value.get("center", _base_value(base, dotted, key))
        ensure(isinstance(center, list) and len(center) > 0 and all(map(_number, center)),
               f"{key}.center", "a list of numbers (a vector config key)", center)
        return Distribution(kind, (float(arg),), tuple(float(c) for c in center))
    ok = {"uniform": lambda a, b: _number(a) and _number(b) and a <= b,
          "log_uniform": lambda a, b: _number(a) and _number(b) and 0 < a <= b,
          "integers": lambda a, b: (isinstance(a, int) and isinstance(b, int)
                                    and not isinstance(a, bool) and not isinstance(b, bool)
                                    and a <= b)}[kind]
    return Distribution(kind, _pair(arg, where, DISTRIBUTIONS[kind], ok))


def _attitude(value: Any) -> AttitudeAxis | None:
    if value is None or value == "uniform":
        return None if value is None else AttitudeAxis()
    expected = "'uniform' or {axis: [x, y, z], angle_deg: [low, high]}"
    ensure(isinstance(value, Mapping) and set(value) == {"axis", "angle_deg"}, "attitude",
           expected, value)
    axis = value["axis"]
    ensure(isinstance(axis, list) and len(axis) == 3 and all(map(_number, axis))
           and any(axis), "attitude.axis", "a non-zero vector [x, y, z] (NED)", axis)
    angles = _pair(value["angle_deg"], "attitude.angle_deg", "[low, high] [deg], low <= high",
                   lambda a, b: _number(a) and _number(b) and a <= b)
    x, y, z = (a / math.sqrt(sum(a * a for a in axis)) for a in axis)
    return AttitudeAxis((x, y, z), (float(angles[0]), float(angles[1])))


def _exclusive(spec: SweepSpec) -> None:
    """A config key in one of set, grid and random; no Euler angle beside ``attitude``."""
    seen: dict[str, str] = {}
    sections = (("set", spec.fixed), ("grid", spec.grid), ("random", spec.random))
    for section, items in sections:
        for k, _ in items:
            if k in seen:
                raise ConfigError(f"{section}.{k}: expected a key in one of set, grid and "
                                  f"random, got it in {seen[k]} too")
            seen[k] = section
            if spec.attitude is not None and k in EULER_KEYS:
                raise ConfigError(f"{section}.{k}: expected no initial Euler angle beside "
                                  "attitude (it sets them), got one")


def spec_from_dict(data: Mapping[str, Any], name: str, folder: Path) -> SweepSpec:
    """Build and check a :class:`SweepSpec` from a mapping; ``base`` is relative to
    ``folder``."""
    for k in data:
        if k not in _TOP_KEYS:
            raise ConfigError(f"{k}: unknown key (expected one of: {', '.join(_TOP_KEYS)})")
    base = data.get("base")
    ensure(isinstance(base, str) and bool(base), "base", "the path of a scenario YAML", base)
    path = os.path.normpath(folder / base)
    base_config = load_config(path)
    grid = _mapping(data.get("grid", {}), "grid")
    for k, values in grid.items():
        ensure(isinstance(values, list) and len(values) > 0, f"grid.{k}",
               "a non-empty list of values", values)
    spec = SweepSpec(
        name=name, base=path, base_config=base_config,
        samples=_integer(data.get("samples", 1), "samples", 1),
        seed=_integer(data.get("seed", 0), "seed", 0),
        chunk_size=_integer(data.get("chunk_size", 50), "chunk_size", 1),
        fixed=tuple(_mapping(data.get("set", {}), "set").items()),
        grid=tuple((k, tuple(v)) for k, v in grid.items()),
        random=tuple((k, _distribution(v, f"random.{k}", k, base_config))
                     for k, v in _mapping(data.get("random", {}), "random").items()),
        attitude=_attitude(data.get("attitude")))
    _exclusive(spec)
    return spec


def load_spec(path: str | Path) -> SweepSpec:
    """Read a sweep spec (named after its file) and its base scenario."""
    path = Path(path)
    return spec_from_dict(read_yaml(path, ()), path.stem, path.parent)
