"""The simulator: the vehicle and the mocap replaced by models, for lockstep runs and for the
real-time SITL vehicle (``sitl_plant`` imports them from here; nothing here imports it).

Data path: **sim** stands in for the vehicle (behind mavlink) and for the motion capture (before
mocap). ``dynamics`` is the plant, eqs. (4a)-(4d) with the identified Blade mQX (``make_plant``),
``batch_dynamics`` the same for many flights at once; ``mocap`` emulates the motion capture
(noise, latency, dropouts: :class:`MocapEmulator`, :class:`MocapBatch`); ``wind`` the
disturbance; ``battery`` the vehicle's 1S LiPo (the SITL vehicle's only); ``lockstep`` flies the
controller against them on simulated time, no clock (``simulate``, ``simulate_batch``;
``gcs-hybrid sim``).
"""
