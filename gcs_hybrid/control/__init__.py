"""The control law of Casau et al.: pure, no clock (every time is an argument), no I/O.

Data path: mocap -> estimation -> **control** -> mavlink; the reference feeds it, the flight (or
the lockstep simulator) calls it once per control step with the predicted state and the reference
sample, and sends the command it returns.

The law that flies is one definition, ``flow_map`` (eqs. 11-45), compiled by ``kernel`` (CasADi,
exact AD, generated C); ``controller`` wraps it with the discrete parts (``path_lifting``,
``hybrid_logic``, the sampled-data integration of z, b1, b2) as :class:`HybridController`
(``update(t, p, v, R, w, ref) -> Command``, each update one compiled call of
``compiled_update``, the Python shell its reference) and the pure ``control_law``;
``batch_controller`` is the same for many flights at once; ``params`` gathers the gains. The
equations spelt out again on numpy arrays with the hand-made AD of ``autodiff``
(``position_loop``, ``desired_attitude``, ``kinematic_level``, ``full_level``, ``saturation``)
make ``oracle``, the independent implementation the kernel is tested against.
"""
