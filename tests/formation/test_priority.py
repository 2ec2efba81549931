"""A run's agents yield the CPU to the bridge (formation.run.priority): the nice value lands where it ranks them."""

from __future__ import annotations

import errno
import os
import subprocess
import sys

from formation.run import priority
from tests.paths import ROOT

_REPORT = ("import os\nfrom formation.run.priority import _group_nice, yield_cpu\nyield_cpu(7)\n"
           "print(os.getpriority(os.PRIO_PROCESS, 0), _group_nice())\n")


def _run(new_session: bool) -> tuple[int, str]:
    out = subprocess.run([sys.executable, "-c", _REPORT], cwd=ROOT, capture_output=True, text=True, check=True,
                         start_new_session=new_session).stdout.split()
    return int(out[0]), out[1]


def test_a_process_in_a_shared_session_lowers_only_itself():
    """Not the leader of its session (an agent sharing the launcher's, or a shell's): its own nice value, and the
    session's group (the user's terminal, say) left as it was."""
    ours = str(priority._group_nice())
    nice, group = _run(new_session=False)
    assert nice == max(7, os.getpriority(os.PRIO_PROCESS, 0))
    assert group == ours


def test_a_session_leader_lowers_its_sessions_group_where_there_are_groups():
    nice, group = _run(new_session=True)
    if priority._autogroups_on():
        assert (nice, group) == (0, "7")
    else:
        assert nice == 7


def test_a_leader_outside_any_autogroup_lowers_itself(monkeypatch, tmp_path):
    """In a CPU cgroup of its own (a container's, CI's), ``/proc/self/autogroup`` reads empty: the group's value would
    rank nothing, so the process's own is set."""
    empty = tmp_path / "autogroup"
    empty.write_text("")
    enabled = tmp_path / "enabled"
    enabled.write_text("1\n")
    monkeypatch.setattr(priority, "_AUTOGROUP", str(empty))
    monkeypatch.setattr(priority, "_AUTOGROUP_ENABLED", str(enabled))
    monkeypatch.setattr(os, "getsid", lambda pid: os.getpid())
    set_to = []
    monkeypatch.setattr(os, "getpriority", lambda which, who: 0)
    monkeypatch.setattr(os, "setpriority", lambda which, who, nice: set_to.append(nice))
    assert priority._group_nice() is None and not priority._autogroups_on()
    priority.yield_cpu(7)
    assert set_to == [7] and empty.read_text() == ""


def test_a_refused_group_write_is_tried_again(monkeypatch):
    """Unprivileged, a group's nice value may change once per 0.1 s machine-wide (EAGAIN): tried again until done."""
    answers = [False, False, True]
    calls = []

    def write(nice):
        calls.append(nice)
        return answers.pop(0)

    monkeypatch.setattr(priority, "_set_group_nice", write)
    monkeypatch.setattr(priority, "_RETRY_S", 0.001)
    priority._retry_group_nice(5)
    assert calls == [5, 5, 5]


def test_only_eagain_is_worth_another_try(monkeypatch, tmp_path):
    def refusing(code):
        def open_(*args, **kwargs):
            raise OSError(code, "refused")
        return open_

    monkeypatch.setattr(priority, "_group_nice", lambda: 0)
    monkeypatch.setattr("builtins.open", refusing(errno.EAGAIN))
    assert priority._set_group_nice(5) is False
    monkeypatch.setattr("builtins.open", refusing(errno.EACCES))
    assert priority._set_group_nice(5) is True  # refused for good: not tried again


def test_a_group_already_low_enough_is_not_written_again(monkeypatch):
    """The launcher lowers its session's group before each free-run agent it forks: written once, not 50 times (each
    write past the first within 0.1 s would be refused and retried, unprivileged)."""
    monkeypatch.setattr(priority, "_group_nice", lambda: 10)

    def no_write(*args, **kwargs):
        raise AssertionError("written again")

    monkeypatch.setattr("builtins.open", no_write)
    assert priority._set_group_nice(10) is True
    assert priority._set_group_nice(5) is True
