"""One clock for the runtime on both sides: nothing outside this package reads the host's clock
or sleeps (a test scans the tree for it).

- :mod:`.wall`: the host's clocks (monotonic, Unix, a stopwatch for measurements) and blocking
  waits, the only place that reads them.
- :mod:`.clock`: :class:`Clock`, what the ground station's flight runtime reads time from and
  waits on: the running asyncio loop's time, which is the host's monotonic clock in a real flight
  (:func:`wall_clock`) and the vehicle's simulated time in lockstep (:func:`sim_clock`).
- :mod:`.wire`: the lockstep channel's messages (TICK, DONE), shared by the SITL vehicle and
  the ground station.
- :mod:`.station_loop`: the ground station's event loop in simulated time, whose ``time()`` is
  the vehicle's and which waits for the vehicle's TICK instead of sleeping.
"""

from gcs_hybrid.clock.clock import Clock, arrivals, sim_clock, wall_clock

__all__ = ["Clock", "arrivals", "sim_clock", "wall_clock"]
