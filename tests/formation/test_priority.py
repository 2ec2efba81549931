"""A run's agents yield the CPU to the bridge (formation.run.priority): the nice value lands where it ranks them."""

from __future__ import annotations

import errno
import os
import subprocess
import sys

from formation.run import priority
from tests.paths import ROOT

_REPORT = ("import os\nfrom formation.run.priority import _group_nice, yield_cpu\nbefore = _group_nice()\n"
           "yield_cpu(7)\nprint(os.getpriority(os.PRIO_PROCESS, 0), before, _group_nice())\n")


def _run(new_session: bool) -> tuple[int, str, str]:
    """The child's nice value after ``yield_cpu(7)``, and its session's group's nice value before and after."""
    out = subprocess.run([sys.executable, "-c", _REPORT], cwd=ROOT, capture_output=True, text=True, check=True,
                         start_new_session=new_session).stdout.split()
    return int(out[0]), out[1], out[2]


def test_a_process_in_a_shared_session_lowers_only_itself():
    """Not the leader of its session (an agent sharing the launcher's, or a shell's): its own nice value, and the
    session's group (the user's terminal, say) left as it was."""
    ours = str(priority._group_nice())
    nice, before, after = _run(new_session=False)
    assert nice == max(7, os.getpriority(os.PRIO_PROCESS, 0))
    assert before == after == ours


def test_a_session_leader_lowers_itself_and_its_sessions_group_where_it_has_one():
    """Its own value ranks it where the group does not (a CPU cgroup of its own, autogroups off); the group's where
    it does. A new session has a group of its own where autogroups are on, and none (the file reads empty) where
    they are off."""
    nice, before, after = _run(new_session=True)
    assert nice == 7
    assert after == ("None" if before == "None" else "7")


def _leader(monkeypatch, tmp_path, autogroup: str) -> tuple[list[int], object]:
    """A faked session leader whose ``/proc/self/autogroup`` reads ``autogroup``: the nice values it sets itself."""
    group = tmp_path / "autogroup"
    group.write_text(autogroup)
    monkeypatch.setattr(priority, "_AUTOGROUP", str(group))
    monkeypatch.setattr(os, "getsid", lambda pid: os.getpid())
    set_to = []
    monkeypatch.setattr(os, "getpriority", lambda which, who: 0)
    monkeypatch.setattr(os, "setpriority", lambda which, who, nice: set_to.append(nice))
    return set_to, group


def test_a_leader_outside_any_autogroup_lowers_itself(monkeypatch, tmp_path):
    """Where ``/proc/self/autogroup`` reads empty (no autogroup: CI's machine) the process's own value is set and no
    group is written."""
    set_to, group = _leader(monkeypatch, tmp_path, "")
    assert priority._group_nice() is None
    priority.yield_cpu(7)
    assert set_to == [7] and group.read_text() == ""


def test_a_leader_in_an_autogroup_lowers_itself_and_the_group(monkeypatch, tmp_path):
    """In a container with a CPU cgroup of its own the file still names a group, which then ranks nothing: the
    process's own value is set as well as the group's."""
    set_to, group = _leader(monkeypatch, tmp_path, "/autogroup-12 nice 0\n")
    priority.yield_cpu(7)
    assert set_to == [7] and group.read_text() == "7"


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
