"""The real-time loops' scheduling priority: raised as far as the OS permits, said in one line,
and given back when the loop ends (the process may go on with other work); with its session's
scheduling group (Linux autogroup) where asked, whether or not the process leads its session (the
ground station started from a terminal does not), never taken from whoever raised it first."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from gcs_hybrid.flight.priority import raised_priority

_AUTOGROUP = Path("/proc/self/autogroup")


def _group_nice() -> int | None:
    try:
        return int(_AUTOGROUP.read_text().split()[-1])
    except (OSError, ValueError, IndexError):  # no autogroup, or a kernel that shows it empty
        return None


def test_the_priority_is_raised_as_the_account_says_then_given_back() -> None:
    before = os.getpriority(os.PRIO_PROCESS, 0)
    with raised_priority(3) as account:
        now = os.getpriority(os.PRIO_PROCESS, 0)
        if account.startswith("raised"):
            assert now == before - 3 and account.endswith(f"(nice {before - 3})")
        else:
            assert account.startswith("normal") and now == before
    assert os.getpriority(os.PRIO_PROCESS, 0) == before


# The session's group is shared with the other wall-clock tests' processes: one at a time.
@pytest.mark.xdist_group("wallclock")
def test_the_session_group_is_raised_with_the_loop_and_given_back() -> None:
    nice, group = os.getpriority(os.PRIO_PROCESS, 0), _group_nice()
    with raised_priority(3, session_group=True) as account:
        if account.startswith("raised") and group is not None and group > nice - 3:
            assert _group_nice() == nice - 3
            assert account == (f"raised scheduling priority (nice {nice - 3}, its session's "
                               f"group at nice {nice - 3})")
        else:
            assert _group_nice() == group
    assert _group_nice() == group


@pytest.mark.xdist_group("wallclock")
def test_a_group_raised_already_is_left_to_whoever_raised_it() -> None:
    """A second loop of the session (or the same one asking again) finds the group at its nice
    value: it leaves it so, and does not give it back when it ends."""
    group = _group_nice()
    with raised_priority(3, session_group=True) as outer:
        raised = _group_nice()
        with raised_priority(0, session_group=True) as inner:
            assert _group_nice() == raised
            if outer.startswith("raised") and raised is not None:
                assert inner.endswith(f"its session's group at nice {raised})")
        assert _group_nice() == raised
    assert _group_nice() == group


@pytest.mark.parametrize("shown", ["", "/autogroup-7 nice", "garbage"])
def test_a_session_group_the_kernel_shows_empty_or_garbled_is_left_alone(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, shown: str) -> None:
    """Some kernels (CI's containers) show ``/proc/self/autogroup`` empty: the loop runs at its
    own raised nice value and says nothing of a group, and nothing is written there."""
    fake = tmp_path / "autogroup"
    fake.write_text(shown)
    monkeypatch.setattr("gcs_hybrid.flight.priority._AUTOGROUP", fake)
    with raised_priority(0, session_group=True) as account:
        assert "session's group" not in account
    assert fake.read_text() == shown
