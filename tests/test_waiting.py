"""The tests' wait helper: it returns as soon as the condition holds and says what it waited for when it never does."""

import time

import pytest

from tests.waiting import wait_until


def test_returns_the_first_truthy_value_without_waiting_out_the_timeout():
    calls = []
    start = time.monotonic()
    assert wait_until(lambda: calls.append(1) or len(calls) >= 3 and "done", 10.0, interval_s=0.001) == "done"
    assert len(calls) == 3 and time.monotonic() - start < 1.0


def test_times_out_with_what_it_waited_for_and_the_last_value():
    with pytest.raises(AssertionError, match=r"timed out after 0.05 s waiting for the moon \(last: 0\)"):
        wait_until(lambda: 0, 0.05, interval_s=0.01, what="the moon")
