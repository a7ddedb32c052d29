"""The SITL vehicle's side of the lockstep (sitl_plant.lockstep.LockstepLoop), against a scripted
station on a real lockstep connection: it steps on its grid, ticks after a step that wrote
something and at the station's wake-up, reads what the station wrote before it steps on, and
free-runs once the station leaves (loudly, as a failure, if it went silent instead)."""

from __future__ import annotations

import socket
import threading

from gcs_hybrid.clock.wire import DONE, TICK, Step, Wire
from sitl_plant.lockstep import Channels, LockstepLoop

RATE_HZ = 1000.0


class _Vehicle:
    """Steps that write a byte to the station every 10th step; input counted as read."""

    def __init__(self) -> None:
        self.written = 0
        self.read = 0
        self.steps: list[int] = []
        self.inputs: list[float] = []

    def step(self, k: int) -> None:
        self.steps.append(k)
        if k % 10 == 0:
            self.written += 1


def _run(script, steps: int, watchdog_s: float = 5.0) -> tuple[_Vehicle, LockstepLoop]:
    listener = socket.create_server(("127.0.0.1", 0))
    vehicle = _Vehicle()
    station_in, vehicle_in = socket.socketpair()  # the station's "link" bytes to the vehicle

    def station() -> None:
        conn, _ = listener.accept()
        wire = Wire(conn)
        wire.read_hello()
        try:
            script(wire, station_in)
        finally:
            wire.close()

    thread = threading.Thread(target=station, daemon=True)
    thread.start()
    wire = Wire(socket.create_connection(listener.getsockname()))
    vehicle_in.setblocking(False)

    def on_input() -> None:
        try:
            vehicle.read += len(vehicle_in.recv(4096))
        except BlockingIOError:
            return
        vehicle.inputs.append(loop.now())

    channels = Channels(out={"link": lambda: vehicle.written}, in_={"link": lambda: vehicle.read})
    loop = LockstepLoop(RATE_HZ, wire, channels, watchdog_s=watchdog_s)
    loop.run(vehicle.step, on_input, [vehicle_in], lambda: len(vehicle.steps) >= steps)
    thread.join(5.0)
    listener.close()
    return vehicle, loop


def test_it_ticks_when_it_wrote_and_at_the_stations_wake_up_and_reads_what_was_written():
    ticks: list[Step] = []

    def script(wire: Wire, link: socket.socket) -> None:
        ticks.append(wire.read_step(TICK, 1))  # t = 0
        wire.send(Step(DONE, 0.0155, (0,)).encode())  # wake me at 15.5 ms
        ticks.append(wire.read_step(TICK, 1))  # the 10th step wrote a byte: t = 10 ms
        wire.send(Step(DONE, 0.0155, (0,)).encode())
        ticks.append(wire.read_step(TICK, 1))  # the wake-up, between two steps
        link.sendall(b"abc")  # what the station writes at 15.5 ms ...
        wire.send(Step(DONE, 1.0, (3,)).encode())  # ... and says it wrote
        ticks.append(wire.read_step(TICK, 1))  # t = 20 ms

    vehicle, loop = _run(script, steps=25)
    assert [(s.t, s.counts) for s in ticks] == [(0.0, (0,)), (0.01, (1,)), (0.0155, (1,)),
                                               (0.02, (2,))]
    assert vehicle.read == 3 and vehicle.inputs[0] == 0.0155  # read at the time it was written
    assert vehicle.steps == list(range(1, 26))  # every grid step, free-running after the station
    assert loop.stats.ended is not None and not loop.stats.failed


def test_a_silent_station_is_a_deadlock_and_a_failure():
    quiet = threading.Event()

    def script(wire: Wire, _link: socket.socket) -> None:
        wire.read_step(TICK, 1)
        quiet.wait(1.0)  # connected, never answering (longer than the watchdog)

    vehicle, loop = _run(script, steps=5, watchdog_s=0.3)
    quiet.set()
    assert loop.stats.failed and "deadlock" in loop.stats.ended
    assert vehicle.steps == [1, 2, 3, 4, 5]  # then on without it
