"""The real-time loops' scheduling priority: raised as far as the OS permits, said in one line,
and given back when the loop ends (the process may go on with other work)."""

from __future__ import annotations

import os

from gcs_hybrid.flight.priority import raised_priority


def test_the_priority_is_raised_as_the_account_says_then_given_back() -> None:
    before = os.getpriority(os.PRIO_PROCESS, 0)
    with raised_priority(3) as account:
        now = os.getpriority(os.PRIO_PROCESS, 0)
        if account.startswith("raised"):
            assert now == before - 3 and account.endswith(f"(nice {before - 3})")
        else:
            assert account.startswith("normal") and now == before
    assert os.getpriority(os.PRIO_PROCESS, 0) == before
