"""Baseline controllers beside the hybrid law, behind its interface: ``geometric`` (tracking on
SE(3), Lee, Leok, McClamroch 2010) and ``cascade`` (PX4-style position P, velocity PID,
attitude P on the quaternion error), both giving thrust and body rates for the rate-input
vehicle. The discontinuous quaternion feedback is the hybrid law's evaluator with h = sign(eta1)
(:func:`gcs_hybrid.control.hybrid_logic.sign_jump`), so it has no module here.

``batch`` holds what the batched baselines share (mask, time steps, the logged state, NaN where
only the hybrid law has it) and ``single`` the one-flight shell (``update(t, p, v, R, w, ref) ->
Command``) over a batch of one; ``factory`` in :mod:`gcs_hybrid.control` picks by
``controller.kind``. Inputs are NED / FRD and SI, rotations body -> NED.
"""
