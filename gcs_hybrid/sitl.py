"""``gcs-hybrid sitl``: the ground station flying the simulated vehicle over real UDP MAVLink.

The plant (``python -m sitl_plant``) runs as a child process on loopback, in its own session (a
Ctrl-C at the terminal reaches the ground station only, which then lands the vehicle), with its
logs under ``RUN_DIR/plant/``. It is started with ``--exit-when-landed-after-offboard-loss``: if the
ground station dies, the plant behaves as a real vehicle would (offboard loss -> land -> disarm)
and then exits by itself. After a normal flight the ground station stops it with SIGTERM.
"""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path
from typing import Any, TextIO

from .config import Config
from .flight import Flight
from .run_dir import write_config

PLANT_STOP_TIMEOUT_S = 10.0


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nobody uses right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_plant(cfg: Config, plant_dir: Path, link_port: int, mocap_port: int) -> subprocess.Popen:
    """Start the plant sending to our link and mocap ports; its config and logs in plant_dir."""
    plant_dir.mkdir(parents=True, exist_ok=True)
    plant_cfg = cfg.replace({"plant.mavlink_url": f"udpout:127.0.0.1:{link_port}",
                             "plant.mocap_url": f"udpout:127.0.0.1:{mocap_port}",
                             "plant.signing_key_file": (cfg.plant.signing_key_file
                                                        or cfg.link.signing_key_file)})
    write_config(plant_dir, plant_cfg)
    out = (plant_dir / "stdout.log").open("w")
    return subprocess.Popen(
        [sys.executable, "-m", "sitl_plant", "--config", str(plant_dir / "config.yaml"),
         "--log-dir", str(plant_dir), "--exit-when-landed-after-offboard-loss"],
        stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)


def stop_plant(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.terminate()
        try:
            return proc.wait(PLANT_STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


async def fly_sitl(cfg: Config, run_dir: Path, out: TextIO = sys.stdout) -> dict[str, Any]:
    """Start the plant, fly the flight against it, stop it; the flight's summary."""
    link_port, mocap_port = free_udp_port(), free_udp_port()
    gs_cfg = cfg.replace({"link.url": f"udpin:127.0.0.1:{link_port}",
                          "mocap_input.url": f"udpin:127.0.0.1:{mocap_port}"})
    flight = Flight(gs_cfg, run_dir, out)
    proc = start_plant(cfg, run_dir / "plant", link_port, mocap_port)
    print(f"sitl: plant pid {proc.pid}, MAVLink on udp 127.0.0.1:{link_port}, "
          f"mocap on udp 127.0.0.1:{mocap_port}, logs in {run_dir / 'plant'}", file=out, flush=True)
    try:
        return await flight.run()
    finally:
        if proc.poll() is not None:
            print(f"sitl: the plant had exited by itself (status {proc.returncode})", file=out,
                  flush=True)
        stop_plant(proc)
