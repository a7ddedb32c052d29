"""The sections of ``python -m bench``, in the order they run, and why ``--quick`` leaves a
section out (the quick run fits in a minute on a 2-core machine)."""

from __future__ import annotations

from bench import (
    bench_batch,
    bench_controller,
    bench_fuzz,
    bench_ground_station,
    bench_link,
    bench_lockstep,
    bench_plant,
    bench_ratios,
    bench_sitl,
    bench_sitl_simulated,
    bench_soak,
    bench_stall,
    bench_startup,
    bench_sweep,
    bench_vehicle_step,
)
from bench.runner import Section

SECTIONS = (
    Section("ratios", "ratios (issue 20): kernel call, update, control step and the hot path's "
            "stages, lockstep flight, batch, SITL in simulated time, latency", bench_ratios.run),
    Section("controller", "controller", lambda ctx: bench_controller.run(),
            "two 20 s flights' updates; the update's figures are in ratios"),
    Section("lockstep", "lockstep", lambda ctx: bench_lockstep.run(),
            "eight flights of 60 s; one a level is in ratios"),
    Section("batch", "batched lockstep", lambda ctx: bench_batch.run(profile=False),
            "1,000 flights of 60 s; a smaller batch is in ratios"),
    Section("sweep", "sweep", lambda ctx: bench_sweep.run(), "8,000 flights of 20 s"),
    Section("plant", "plant", lambda ctx: bench_plant.run()),
    Section("frame-reader", "frame reader", lambda ctx: bench_link.run()),
    Section("cold-start", "cold start", lambda ctx: bench_startup.run(),
            "twelve fresh processes"),
    Section("vehicle-step", "SITL vehicle step", lambda ctx: bench_vehicle_step.run(),
            "a SITL vehicle stepped through 20 s of flight and a landing"),
    Section("sitl-simulated", "SITL in simulated time", lambda ctx: bench_sitl_simulated.run(),
            "two SITL flights and two simulations of 75 s; one shorter flight is in ratios"),
    Section("sitl-realtime", "SITL vehicle", lambda ctx: bench_sitl.run(ctx.seconds),
            "real-time SITL runs"),
    Section("ground-station", "ground station",
            lambda ctx: bench_ground_station.run(ctx.seconds, ctx.once(bench_ground_station.fly)),
            "real-time SITL flights"),
    Section("stall", "stalls in real time (issue 19): the station or the vehicle stopped "
            "beside a busy loop", lambda ctx: bench_stall.run(ctx.quick, ctx.note),
            "20 real-time SITL flights with a stall, about 10 minutes"),
    Section("fuzz", "fuzz", lambda ctx: bench_fuzz.run(), "a real-time SITL flight under fuzz"),
    Section("soak", "soak", lambda ctx: bench_soak.run(ctx.soak_minutes),
            "a real-time SITL flight of minutes"),
)
