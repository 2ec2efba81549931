"""Waiting in tests: poll for a condition with a timeout, never sleep a fixed time and hope."""

from __future__ import annotations

import time
from typing import Callable, TypeVar

T = TypeVar("T")


def wait_until(predicate: Callable[[], T], timeout_s: float, interval_s: float = 0.02, what: str = "") -> T:
    """Call ``predicate`` every ``interval_s`` until it returns something truthy, and return that.

    Raises AssertionError naming ``what`` was awaited (and the last value seen) after ``timeout_s``.
    The predicate is always called once more at the deadline, so a slow machine fails only when
    the condition really did not come true in time.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what or repr(predicate)} (last: {value!r})")
        time.sleep(interval_s)
