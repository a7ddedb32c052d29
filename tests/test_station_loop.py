"""The ground station's event loop in simulated time (gcs_hybrid.clock.station_loop), against a
scripted vehicle on the other end of a real lockstep connection (a thread speaking the wire
protocol of gcs_hybrid.clock.wire): its time is the vehicle's, a wait lasts vehicle time, the
bytes a TICK names are read before anything is done at its time, and a vehicle that leaves or
goes silent ends the lockstep as documented."""

from __future__ import annotations

import asyncio
import socket
import threading
import time
from collections.abc import Callable

from gcs_hybrid.clock.station_loop import StationLoop
from gcs_hybrid.clock.wire import DONE, TICK, Hello, PeerGoneError, Step, Wire

HELLO = Hello(out=("link",), in_=("link",))


def _fly(script: Callable[[Wire, socket.socket], None], station: Callable[[StationLoop], object],
         watchdog_s: float = 5.0) -> tuple[object, StationLoop]:
    """Run ``station(loop)`` (a coroutine function) on a StationLoop attached to a vehicle
    thread running ``script(wire, udp)``; ``udp`` sends to the station's UDP socket."""
    listener = socket.create_server(("127.0.0.1", 0))
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def vehicle() -> None:
        wire = Wire(socket.create_connection(listener.getsockname()))
        wire.send(HELLO.encode())
        try:
            script(wire, udp)
        finally:
            wire.close()

    thread = threading.Thread(target=vehicle, daemon=True)
    thread.start()
    conn, _ = listener.accept()
    loop = StationLoop()
    wire = Wire(conn)
    loop.attach(wire, wire.read_hello(), watchdog_s=watchdog_s)
    try:
        result = loop.run_until_complete(station(loop))
    finally:
        loop.close()
        thread.join(5.0)
        listener.close()
        udp.close()
    return result, loop


def _tick(wire: Wire, t: float, written: int = 0) -> Step:
    wire.send(Step(TICK, t, (written,)).encode())
    return wire.read_step(DONE, 1)


def test_a_wait_lasts_vehicle_time_and_the_station_names_its_next_wake_up() -> None:
    dones: list[Step] = []

    def script(wire: Wire, _udp: socket.socket) -> None:
        dones.append(_tick(wire, 0.0))
        dones.append(_tick(wire, 0.1))  # before the station's wake-up: it sleeps on
        try:
            _tick(wire, dones[0].t)  # its wake-up: the sleep ends, and so does the station
        except PeerGoneError:
            return

    async def station(loop: StationLoop) -> tuple[float, float]:
        t0 = loop.time()
        await asyncio.sleep(0.25)
        return t0, loop.time()

    started = time.monotonic()
    (t0, t1), loop = _fly(script, station)
    assert (t0, t1) == (0.0, 0.25)
    assert [d.t for d in dones] == [0.25, 0.25]  # its next wake-up, each time asked
    assert loop.failure is None and loop.ticks == 3
    assert time.monotonic() - started < 5.0  # no wall-clock sleep of its own


def test_the_bytes_a_tick_names_are_read_at_its_time_before_its_timers() -> None:
    """The datagram leaves 0.2 s of wall time after the TICK naming it: the station still reads
    it at the TICK's time, before the timer due then, and counts itself done only after."""
    seen: list[tuple[str, float]] = []

    def script(wire: Wire, udp: socket.socket) -> None:
        _tick(wire, 0.0)
        data = b"x" * 40
        wire.send(Step(TICK, 0.5, (len(data),)).encode())
        time.sleep(0.2)
        udp.sendto(data, ("127.0.0.1", port[0]))
        try:
            wire.read_step(DONE, 1)
        except PeerGoneError:  # the station's coroutine ended at 0.5: it answers no more
            return

    port: list[int] = []

    async def station(loop: StationLoop) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.setblocking(False)
        port.append(sock.getsockname()[1])
        got = [0]

        def readable() -> None:
            data = sock.recv(65535)
            got[0] += len(data)
            seen.append(("datagram", loop.time()))

        loop.add_reader(sock.fileno(), readable)
        loop.watch_input("link", lambda: got[0], sock.fileno(), datagram=True)
        loop.call_at(0.5, lambda: seen.append(("timer", loop.time())))
        await asyncio.sleep(0.5)
        loop.remove_reader(sock.fileno())
        sock.close()

    _fly(script, station)
    assert seen == [("datagram", 0.5), ("timer", 0.5)]


def test_a_vehicle_that_leaves_leaves_the_station_free_running() -> None:
    def script(wire: Wire, _udp: socket.socket) -> None:
        _tick(wire, 1.0)

    async def station(loop: StationLoop) -> float:
        await asyncio.sleep(30.0)  # a failsafe's wait, say: over at once in wall time
        return loop.time()

    started = time.monotonic()
    t, loop = _fly(script, station)
    assert t == 30.0
    assert loop.failure is None
    assert loop.ended is not None and loop.ended[0] == 1.0 and "closed" in loop.ended[1]
    assert time.monotonic() - started < 5.0


def test_a_silent_vehicle_is_a_deadlock_named_as_one() -> None:
    quiet = threading.Event()

    def script(wire: Wire, _udp: socket.socket) -> None:
        _tick(wire, 2.0)
        quiet.wait(10.0)  # connected, never ticking again

    async def station(loop: StationLoop) -> float:
        await asyncio.sleep(5.0)
        quiet.set()
        return loop.time()

    t, loop = _fly(script, station, watchdog_s=0.3)
    assert loop.failure is not None and "deadlock" in loop.failure
    assert t == 5.0  # free-running after it: the wait ends, the flight's logs get written
