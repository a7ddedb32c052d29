"""``gcs-hybrid sitl``: the ground station flying the simulated vehicle over real UDP MAVLink.

In simulated time by default (:func:`run_sitl`): the plant connects to the ground station's
lockstep listener (TCP on the loopback) and owns the clock; the ground station runs its flight on
a :class:`~gcs_hybrid.clock.station_loop.StationLoop` whose time is the vehicle's, so the flight
is the same every run and as fast as the two processes can go, whatever the machine's load
(the summary's ``realtime_factor``). ``realtime``: both on the wall clock, as a real flight is
(for rehearsing a real setup and for measuring latencies).

The plant (``python -m sitl_plant``) runs as a child process on loopback, in its own session (a
Ctrl-C at the terminal reaches the ground station only, which then lands the vehicle), with its
logs under ``RUN_DIR/plant/``. It is started with ``--exit-when-gcs-gone``: if the ground station
dies, the plant behaves as a real vehicle would (offboard loss or data-link loss -> land ->
disarm) and then exits by itself. After a normal flight the ground station stops it with SIGTERM;
after one that may have left it in the air (an error, a landing no longer watched) it first lets
it land itself that way (:func:`let_vehicle_land`): the station's cleanup never stops it flying.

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
from pathlib import Path
from typing import Any, TextIO

from gcs_hybrid.clock import Clock, sim_clock, wall, wall_clock
from gcs_hybrid.clock.station_loop import StationLoop
from gcs_hybrid.clock.wire import LockstepError, Wire
from gcs_hybrid.config import Config
from gcs_hybrid.errors import LinkError
from gcs_hybrid.flight.flight import Flight
from gcs_hybrid.flight.phases import Phase
from gcs_hybrid.mavlink.endpoint import Endpoint, Kind
from gcs_hybrid.runlog.run_dir import write_config

PLANT_STOP_TIMEOUT_S = 10.0
#: The longest wait for the plant to land its vehicle and exit by itself after a flight that may
#: have left it in the air [s, wall]: its offboard-loss failsafe after 1 s (data-link loss:
#: ``plant.gcs_timeout_s``, 10 s), AUTO.LAND at 0.7 m/s, its land detector; in simulated time
#: it free-runs, faster than real time.
PLANT_LAND_TIMEOUT_S = 60.0
#: The phases a flight ends in with the vehicle on the floor: never armed, or its disarm seen.
ON_THE_FLOOR = frozenset((Phase.PREFLIGHT, Phase.DISARMED))
#: The longest wait for the plant to open its end of a serial link, or to connect to the lockstep
#: listener [s, wall].
PLANT_OPEN_TIMEOUT_S = 20.0
#: How often those waits look whether the plant is still running [s, wall].
_POLL_S = 0.02


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nobody uses right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _loopback(kind: Kind, port: int) -> Endpoint:
    """The endpoint ``kind``:127.0.0.1:``port``."""
    return Endpoint(kind, host="127.0.0.1", port=port)


def start_plant(cfg: Config, plant_dir: Path, link: int | str, mocap_port: int,
                lockstep_port: int | None = None) -> subprocess.Popen:
    """Start the plant sending to our mocap port and to our link port (an int: udpout there on
    loopback) or on the MAVLink URL ``link``, in lockstep with our listener at
    ``lockstep_port`` (None: in real time); its config and logs in plant_dir."""
    plant_dir.mkdir(parents=True, exist_ok=True)
    mavlink_url = link if isinstance(link, str) else str(_loopback(Kind.UDPOUT, link))
    plant_cfg = cfg.replace({"plant.mavlink_url": mavlink_url,
                             "plant.mocap_url": str(_loopback(Kind.UDPOUT, mocap_port)),
                             "plant.signing_key_file": (cfg.plant.signing_key_file
                                                        or cfg.link.signing_key_file)})
    write_config(plant_dir, plant_cfg)
    lockstep = [] if lockstep_port is None else ["--lockstep", f"127.0.0.1:{lockstep_port}"]
    with (plant_dir / "stdout.log").open("w") as out:  # the child writes its own copy of it
        return subprocess.Popen(
            [sys.executable, "-m", "sitl_plant", "--config", str(plant_dir / "config.yaml"),
             "--log-dir", str(plant_dir), "--exit-when-gcs-gone", *lockstep],
            stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True)


def may_be_flying(flight: Flight) -> bool:
    """Whether the vehicle of ``flight``, over, may be in the air: it went past the pre-flight
    phase, its disarm was not seen, and it was last heard armed."""
    return flight.phases.phase not in ON_THE_FLOOR and flight.conn.telemetry.state.armed


def let_vehicle_land(proc: subprocess.Popen, phase: Phase, out: TextIO) -> None:
    """Let the vehicle of a flight that ended in ``phase`` in the air (:func:`may_be_flying`:
    an error, or its landing no longer watched) land itself before it is stopped: its station
    gone, its own failsafe (offboard loss, data-link loss) lands and disarms it, and the plant
    (``--exit-when-gcs-gone``) then exits by itself. Waits for that at most
    PLANT_LAND_TIMEOUT_S; the caller stops a plant still running then."""
    print(f"sitl: the flight ended in its {phase} phase, the vehicle last heard armed: it lands "
          f"itself before the plant is stopped (at most {PLANT_LAND_TIMEOUT_S:g} s)", file=out,
          flush=True)
    try:
        status = proc.wait(PLANT_LAND_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        print("sitl: the plant did not exit by itself: stopped", file=out, flush=True)
        return
    print(f"sitl: the plant exited by itself (status {status})", file=out, flush=True)


def stop_plant(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.terminate()
        try:
            return proc.wait(PLANT_STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


async def wait_for_device(proc: subprocess.Popen, device: Path, plant_dir: Path,
                          clock: Clock) -> None:
    """Wait until the plant has linked its pseudo-terminal at ``device`` (LinkError if it
    exits or takes longer than PLANT_OPEN_TIMEOUT_S)."""
    waited = wall.Stopwatch()
    while not device.exists():
        if proc.poll() is not None or waited.elapsed() > PLANT_OPEN_TIMEOUT_S:
            raise LinkError(f"link.url serial:{device}: the plant did not open its radio "
                            f"(see {plant_dir / 'stdout.log'})")
        await clock.sleep(_POLL_S)


def accept_plant(listener: socket.socket, proc: subprocess.Popen, plant_dir: Path) -> Wire:
    """The plant's lockstep connection (LinkError if it exits or does not connect within
    PLANT_OPEN_TIMEOUT_S). Blocking: nothing else runs before the plant owns the clock."""
    listener.settimeout(_POLL_S)
    waited = wall.Stopwatch()
    while True:
        try:
            conn, _ = listener.accept()
        except TimeoutError:
            if proc.poll() is not None or waited.elapsed() > PLANT_OPEN_TIMEOUT_S:
                raise LinkError(f"sitl: the plant did not connect to the lockstep channel "
                                f"(see {plant_dir / 'stdout.log'})") from None
            continue
        return Wire(conn)


def run_sitl(cfg: Config, run_dir: Path, out: TextIO = sys.stdout, *, realtime: bool = False,
             dry_run: bool = False, force: bool = False) -> dict[str, Any]:
    """:func:`fly_sitl` on an event loop of its own: a :class:`StationLoop` (simulated time)
    unless ``realtime``."""
    if realtime:
        return asyncio.run(fly_sitl(cfg, run_dir, out, realtime=True, dry_run=dry_run,
                                    force=force))
    with asyncio.Runner(loop_factory=StationLoop) as runner:
        return runner.run(fly_sitl(cfg, run_dir, out, dry_run=dry_run, force=force))


async def fly_sitl(cfg: Config, run_dir: Path, out: TextIO = sys.stdout, *,
                   realtime: bool = False, dry_run: bool = False,
                   force: bool = False) -> dict[str, Any]:
    """Start the plant, fly the flight against it (or only its GO / NO-GO checks: ``dry_run``;
    ``force``: arm despite a NO-GO), stop it; the flight's summary. In simulated time (run on a
    :class:`StationLoop`: :func:`run_sitl`) unless ``realtime``; LockstepError after the
    flight if the lockstep broke during it."""
    loop = asyncio.get_running_loop()
    if not realtime and not isinstance(loop, StationLoop):
        raise TypeError("fly_sitl in simulated time runs on a StationLoop (use run_sitl)")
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
    listener = None if realtime else socket.create_server(("127.0.0.1", 0))
    lockstep_port = None if listener is None else listener.getsockname()[1]
    proc = start_plant(cfg, plant_dir, plant_link, mocap_port, lockstep_port)
    mocap = f"mocap on udp 127.0.0.1:{mocap_port} in frame {cfg.mocap.output_frame}"
    if cfg.mocap_input.source == "motioncapture":
        mocap += (f" (standing in for {cfg.mocap_input.backend} at {cfg.mocap_input.hostname}, "
                  f"read as mocap_input.frame {cfg.mocap_input.frame})")
    timing = "real time" if realtime else "simulated time"
    print(f"sitl: plant pid {proc.pid}, {where}, {mocap}, {timing}, logs in {plant_dir}",
          file=out, flush=True)
    wire, flight = None, None
    try:
        if listener is not None:
            assert isinstance(loop, StationLoop)
            with listener:
                wire = accept_plant(listener, proc, plant_dir)
            loop.attach(wire, wire.read_hello())
            clock = sim_clock(loop.time, loop)
        else:
            clock = wall_clock()
        if isinstance(plant_link, str):
            await wait_for_device(proc, device, plant_dir, clock)
        flight = Flight(gs_cfg, run_dir, out, clock, dry_run=dry_run, force=force)
        summary = await flight.run()
    finally:
        if wire is not None:
            wire.close()  # the plant, its station gone, free-runs until stopped
        if proc.poll() is not None:
            print(f"sitl: the plant had exited by itself (status {proc.returncode})", file=out,
                  flush=True)
        elif flight is not None and may_be_flying(flight):
            let_vehicle_land(proc, flight.phases.phase, out)
        stop_plant(proc)
    if isinstance(loop, StationLoop):
        if loop.failure is not None:
            raise LockstepError(f"{loop.failure} (the flight's logs are in {run_dir})")
        if loop.ended is not None:
            t, why = loop.ended
            print(f"sitl: the vehicle left the lockstep at t = {t:.3f} s ({why}); the station "
                  f"free-ran to its end", file=out, flush=True)
    return summary
