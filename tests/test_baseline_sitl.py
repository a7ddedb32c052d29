"""A baseline controller flies the SITL vehicle over MAVLink: the flight's control step builds
the law ``controller.kind`` names with the factory the lockstep simulator uses, so
``gcs-hybrid sitl --set controller.kind=geometric`` takes off, holds and lands as the hybrid law
does (the short hover of tests/test_link_chaos.py, in simulated time)."""

from __future__ import annotations

from tests.test_link_chaos import _assert_flown_as_planned, _fly, _hover_error

#: Lee's geometric law after the 1.2 s takeoff: the largest tracking error over the hover [m],
#: set by its vertical overshoot at the end of the takeoff (measured 4.4-5.9 cm in 13 flights and
#: once over 8 cm, on the shared machine), and over the hover's last second (measured 1.1-1.4
#: cm): about twice each, as physical bounds.
GEOMETRIC_HOVER_ERR_M = 0.15
GEOMETRIC_HELD_ERR_M = 0.03


def test_the_geometric_law_takes_off_holds_and_lands_over_mavlink(tmp_path):
    run = tmp_path / "geometric"
    summary, out, _ = _fly(run, **{"controller.kind": "geometric"})
    _assert_flown_as_planned(summary, out, run, GEOMETRIC_HOVER_ERR_M)
    held = _hover_error(run, last_s=1.0)
    print(f"{run.name}: error max over the hover's last second {100 * held:.1f} cm")
    assert held < GEOMETRIC_HELD_ERR_M
    assert summary["jumps"] == 0
    assert "h= -" in out  # the status line of a law without h
