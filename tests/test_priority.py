"""The real-time loops' scheduling priority: raised as far as the OS permits, said in one line,
and given back when the loop ends (the process may go on with other work)."""

from __future__ import annotations

import os
import sys

import pytest

from gcs_hybrid.priority import raised_priority


def _now() -> tuple[int, int]:
    policy = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else 0
    return policy, os.getpriority(os.PRIO_PROCESS, 0)


def test_the_priority_is_raised_as_the_account_says_then_given_back() -> None:
    before = _now()
    with raised_priority(5, 3) as account:
        policy, nice = _now()
        if account.startswith("real-time"):
            assert policy & ~getattr(os, "SCHED_RESET_ON_FORK", 0) == os.SCHED_RR
            assert os.sched_getparam(0).sched_priority == 5
        elif account.startswith("raised"):
            assert nice == before[1] - 3
        else:
            assert account.startswith("normal") and (policy, nice) == before
    assert _now() == before


@pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="no SCHED_RR here")
def test_children_of_a_raised_loop_run_at_the_normal_policy() -> None:
    with raised_priority(5, 3) as account:
        if not account.startswith("real-time"):
            pytest.skip("SCHED_RR not permitted here")
        pid = os.fork()
        if pid == 0:
            os._exit(0 if os.sched_getscheduler(0) == os.SCHED_OTHER else 1)
        _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0, sys.platform
