"""The reference trajectory and the check that a configuration can fly it.

Data path: **reference** -> control (the law tracks the reference sample of eq. 5 at each
control time). ``trajectory`` holds r(t) = (p_d and four derivatives, R_d, w_d, w_d'): hover,
circle (eq. 57), figure-eight, the C4 takeoff and landing blends, built by
``reference_from_config``; ``feasibility`` checks Assumption 1 (eq. 7) and the thrust bound of
eq. (59) (``check_feasibility``, ``require_feasible``).
"""
