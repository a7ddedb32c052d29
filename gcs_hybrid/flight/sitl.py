"""``gcs-hybrid sitl``: the ground station flying the simulated vehicle over real UDP MAVLink.

The plant (``python -m sitl_plant``) runs as a child process on loopback, in its own session (a
Ctrl-C at the terminal reaches the ground station only, which then lands the vehicle), with its
logs under ``RUN_DIR/plant/``. It is started with ``--exit-when-gcs-gone``: if the ground station
dies, the plant behaves as a real vehicle would (offboard loss or data-link loss -> land ->
disarm) and then exits by itself. After a normal flight the ground station stops it with SIGTERM.

With a serial ``link.url`` (``serial:PATH:BAUD``, a radio) the link is a pseudo-terminal the
plant opens at ``RUN_DIR/radio.tty`` (PATH is not used) behind its emulated SiK-class radio
pair at BAUD (``plant.radio``); the ground station opens it as its radio once it is there.
The plant's emulated mocap (ATT_POS_MOCAP in ``mocap.output_frame``) stands in for the mocap
system: a ``motioncapture`` source (a Vicon, an OptiTrack) is read from it as MAVLink, converted
from ``mocap_input.frame`` as the real system's poses would be, so a ``config/fly/`` file's dry
run and flight run against the simulated vehicle unchanged.
"""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from gcs_hybrid.config import Config
from gcs_hybrid.errors import LinkError
from gcs_hybrid.flight.flight import Flight
from gcs_hybrid.mavlink.endpoint import Endpoint, Kind
from gcs_hybrid.runlog.run_dir import write_config

PLANT_STOP_TIMEOUT_S = 10.0
#: The longest wait for the plant to open its end of a serial link [s].
PLANT_OPEN_TIMEOUT_S = 10.0


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nobody uses right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _loopback(kind: Kind, port: int) -> Endpoint:
    """The endpoint ``kind``:127.0.0.1:``port``."""
    return Endpoint(kind, host="127.0.0.1", port=port)


def start_plant(cfg: Config, plant_dir: Path, link: int | str,
                mocap_port: int) -> subprocess.Popen:
    """Start the plant sending to our mocap port and to our link port (an int: udpout there on
    loopback) or on the MAVLink URL ``link``; its config and logs in plant_dir."""
    plant_dir.mkdir(parents=True, exist_ok=True)
    mavlink_url = link if isinstance(link, str) else str(_loopback(Kind.UDPOUT, link))
    plant_cfg = cfg.replace({"plant.mavlink_url": mavlink_url,
                             "plant.mocap_url": str(_loopback(Kind.UDPOUT, mocap_port)),
                             "plant.signing_key_file": (cfg.plant.signing_key_file
                                                        or cfg.link.signing_key_file)})
    write_config(plant_dir, plant_cfg)
    out = (plant_dir / "stdout.log").open("w")
    return subprocess.Popen(
        [sys.executable, "-m", "sitl_plant", "--config", str(plant_dir / "config.yaml"),
         "--log-dir", str(plant_dir), "--exit-when-gcs-gone"],
        stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)


def stop_plant(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.terminate()
        try:
            return proc.wait(PLANT_STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


async def wait_for_device(proc: subprocess.Popen, device: Path, plant_dir: Path) -> None:
    """Wait until the plant has linked its pseudo-terminal at ``device`` (LinkError if it
    exits or takes longer than PLANT_OPEN_TIMEOUT_S)."""
    end = time.monotonic() + PLANT_OPEN_TIMEOUT_S
    while not device.exists():
        if proc.poll() is not None or time.monotonic() > end:
            raise LinkError(f"link.url serial:{device}: the plant did not open its radio "
                            f"(see {plant_dir / 'stdout.log'})")
        await asyncio.sleep(0.02)


async def fly_sitl(cfg: Config, run_dir: Path, out: TextIO = sys.stdout, *,
                   dry_run: bool = False, force: bool = False) -> dict[str, Any]:
    """Start the plant, fly the flight against it (or only its GO / NO-GO checks: ``dry_run``;
    ``force``: arm despite a NO-GO), stop it; the flight's summary."""
    mocap_port = free_udp_port()
    plant_dir = run_dir / "plant"
    link = cfg.link.endpoint()
    if link.kind is Kind.SERIAL:
        device = run_dir / "radio.tty"
        link_url = str(Endpoint.serial(str(device), link.baud))
        plant_link: int | str = link_url
        where = f"MAVLink on {link_url} (emulated radio)"
    else:
        link_port = free_udp_port()
        link_url, plant_link = str(_loopback(Kind.UDPIN, link_port)), link_port
        where = f"MAVLink on udp 127.0.0.1:{link_port}"
    gs_cfg = cfg.replace({"link.url": link_url, "mocap_input.source": "mavlink",
                          "mocap_input.url": str(_loopback(Kind.UDPIN, mocap_port))})
    flight = Flight(gs_cfg, run_dir, out, dry_run=dry_run, force=force)
    proc = start_plant(cfg, plant_dir, plant_link, mocap_port)
    mocap = f"mocap on udp 127.0.0.1:{mocap_port} in frame {cfg.mocap.output_frame}"
    if cfg.mocap_input.source == "motioncapture":
        mocap += (f" (standing in for {cfg.mocap_input.backend} at {cfg.mocap_input.hostname}, "
                  f"read as mocap_input.frame {cfg.mocap_input.frame})")
    print(f"sitl: plant pid {proc.pid}, {where}, {mocap}, logs in {plant_dir}", file=out,
          flush=True)
    try:
        if isinstance(plant_link, str):
            await wait_for_device(proc, device, plant_dir)
        return await flight.run()
    finally:
        if proc.poll() is not None:
            print(f"sitl: the plant had exited by itself (status {proc.returncode})", file=out,
                  flush=True)
        stop_plant(proc)
