"""``sitl-plant``: the identified mQX as a real-time MAVLink vehicle (PX4 face).

    sitl-plant [--config FILE] [--set key=value ...] [--log-dir DIR]
               [--exit-when-gcs-gone] [--lockstep HOST:PORT]

Prints where it talks, runs until SIGINT / SIGTERM (or, with ``--exit-when-gcs-gone``, until its
ground station is gone and it is disarmed on the floor: landed by an offboard-loss failsafe, or
no GCS HEARTBEAT for ``plant.gcs_timeout_s``), then prints the counts as one JSON line
(``sitl-plant: counts {...}``), also written to ``counts.json`` in the log directory.

In real time by default; with ``--lockstep HOST:PORT`` (a ground station's lockstep listener on
the loopback, :mod:`gcs_hybrid.clock.wire`) in simulated time, in lockstep with that station
(exit status 1 if the lockstep broke: a deadlock, or garbage on its channel).
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import sys
from collections.abc import Sequence
from pathlib import Path

from gcs_hybrid.clock import wall
from gcs_hybrid.clock.wire import Wire
from gcs_hybrid.config import Config, config_from_dict, load_config, parse_overrides
from gcs_hybrid.errors import GcsError
from sitl_plant.lockstep import LockstepLoop
from sitl_plant.vehicle import SitlVehicle, check_sitl_config, describe

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "config" / "sitl.yaml"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sitl-plant", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", help="YAML config (default: config/sitl.yaml if present, "
                                    "else the built-in defaults)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, e.g. --set plant.mavlink_url=udpin:127.0.0.1:0")
    p.add_argument("--log-dir", help="where link.tlog, state.csv, counts.json go "
                                     "(default: <sim.logs_dir>/sitl-plant-<UTC time>)")
    p.add_argument("--exit-when-gcs-gone", "--exit-when-landed-after-offboard-loss",
                   action="store_true",
                   help="exit by itself once the ground station is gone and the vehicle is "
                        "disarmed on the floor: landed by an offboard-loss failsafe, or no GCS "
                        "HEARTBEAT for plant.gcs_timeout_s (for a plant started by a ground "
                        "station; the second spelling is the old one)")
    p.add_argument("--lockstep", metavar="HOST:PORT",
                   help="fly in simulated time, in lockstep with the ground station listening "
                        "there (its lockstep channel, TCP on the loopback)")
    return p


#: The longest wait to connect to the ground station's lockstep listener [s].
LOCKSTEP_CONNECT_S = 10.0


def _lockstep(address: str | None) -> Wire | None:
    """The lockstep connection to ``HOST:PORT`` (None: real time); OSError if it cannot."""
    if address is None:
        return None
    host, _, port = address.rpartition(":")
    sock = socket.create_connection((host, int(port)), timeout=LOCKSTEP_CONNECT_S)
    return Wire(sock)


def _config(args: argparse.Namespace) -> Config:
    """The config of ``--config`` (else config/sitl.yaml, else the defaults) with ``--set``."""
    overrides = parse_overrides(args.set)
    if args.config is not None:
        cfg = load_config(args.config, overrides)
    elif DEFAULT_CONFIG.is_file():
        cfg = load_config(DEFAULT_CONFIG, overrides)
    else:
        cfg = config_from_dict({}, overrides)
    check_sitl_config(cfg)
    return cfg


def _run(args: argparse.Namespace) -> int:
    cfg = _config(args)
    stamp = wall.utc_stamp()
    log_dir = Path(args.log_dir or Path(cfg.sim.logs_dir) / f"sitl-plant-{stamp}")
    stop: list[str] = []

    def on_signal(signum: int, _frame: object) -> None:
        stop.append(signal.Signals(signum).name)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        vehicle = SitlVehicle(cfg, log_dir, args.exit_when_gcs_gone, _lockstep(args.lockstep))
    except OSError as exc:  # the machine's, not the input's: exit status 1
        print(f"sitl-plant: cannot open its sockets, its log dir or the lockstep channel: {exc}",
              file=sys.stderr)
        return 1
    for line in describe(vehicle):
        print(f"sitl-plant: {line}", flush=True)
    try:
        vehicle.run(lambda: bool(stop))
    finally:
        counts = vehicle.close()
    print(f"sitl-plant: ran with {vehicle.priority}", flush=True)
    reason = vehicle.stop_reason or (stop[0] if stop else "stopped")
    print(f"sitl-plant: stopped ({reason})", flush=True)
    print(f"sitl-plant: counts {json.dumps(counts)}", flush=True)
    # A lockstep that broke (a deadlock, garbage on its channel) fails the run, after the logs.
    broke = isinstance(vehicle.loop, LockstepLoop) and vehicle.loop.stats.failed
    return 1 if broke else 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return _run(args)
    except GcsError as exc:  # bad input or a refused operation: one line; a bug shows its traceback
        print(f"sitl-plant: {exc}", file=sys.stderr)
        return exc.exit_status

if __name__ == "__main__":
    sys.exit(main())
