"""Cost against the number of aircraft: one scenario's formation grown to N, flown in one process and over MAVLink.

``formation bench-scale SCENARIO --counts 5 10 20 50`` writes the scenario with
``[formation] count = N`` (and ``--duration``) into the output directory, so that the bridge
and the agents of a MAVLink run read the same file, and flies each: in one process
(kinematic) and over MAVLink in lockstep (the bridge and N agent processes). It records the
wall time, the real-time factor, the cost per aircraft-step, the collisions and the peak
memory, and writes ``scale.json``, ``scale.md`` and ``scale.png``. Memory: in one process its
peak resident size (``getrusage``); over MAVLink the largest sum of the resident sizes of this
process and its children, sampled every 0.2 s from ``/proc`` (Linux), and the largest single
child. (``RUSAGE_CHILDREN`` would not do: a child's peak includes the parent's pages it held
between fork and exec.)
"""

from __future__ import annotations

import json
import os
import re
import resource
import threading
import time
from pathlib import Path
from typing import TextIO

from formation.results.metrics import format_metric

__all__ = ["scaled_scenario_file", "bench_scale", "scale_table", "MemorySampler"]


def scaled_scenario_file(source: Path, count: int, duration_s: float, out_dir: Path) -> Path:
    """A copy of ``source`` with ``[formation] count = count`` and ``duration_s``; ValueError if it has no count key."""
    text = source.read_text(encoding="utf-8")
    text, n_count = re.subn(r"(?m)^count\s*=\s*\d+", f"count = {count}", text)
    text, n_duration = re.subn(r"(?m)^duration_s\s*=\s*[0-9.eE+-]+", f"duration_s = {duration_s!r}", text)
    if n_count != 1 or n_duration != 1:
        raise ValueError(f"{source}: bench-scale needs a generated formation ([formation] count) and a duration_s")
    path = out_dir / f"{source.stem}_{count}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _self_peak_rss_mb() -> float:
    """Peak resident memory (MB) of this process."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _proc_mb(path: str, key: str) -> float | None:
    """The size (MB) on the line of ``path`` (a /proc file, in kB) that starts with ``key``; None if there is none."""
    try:
        with open(path, encoding="ascii") as f:
            for line in f:
                if line.startswith(key):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def _rss_mb(pid: int) -> float:
    size = _proc_mb(f"/proc/{pid}/status", "VmRSS:")
    return 0.0 if size is None else size


def _pss_mb(pid: int) -> float:
    """The process's proportional set size (MB): its private pages, and its share of those it shares (the agents
    forked from one launcher share most of theirs); its resident size where the kernel has no smaps_rollup."""
    size = _proc_mb(f"/proc/{pid}/smaps_rollup", "Pss:")
    return _rss_mb(pid) if size is None else size


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (children, their children, ...), from /proc."""
    parent_of = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat", encoding="ascii") as f:
                    parent_of[int(entry)] = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
    out, frontier = [], [pid]
    while frontier:
        below = [c for c, p in parent_of.items() if p in frontier]
        out += below
        frontier = below
    return out


class MemorySampler:
    """The largest total (proportional set sizes: shared pages counted once) and the largest single resident size
    (MB) of this process and every process below it, sampled every 0.2 s while a MAVLink run flies."""

    def __init__(self) -> None:
        self.total_mb = 0.0
        self.child_mb = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> "MemorySampler":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def _run(self) -> None:
        me = os.getpid()
        while not self._stop.wait(0.2):
            below = _descendants(me)
            self.total_mb = max(self.total_mb, _pss_mb(me) + sum(_pss_mb(c) for c in below))
            self.child_mb = max([self.child_mb, *(_rss_mb(c) for c in below)])


def _row(n: int, transport: str, metrics: dict, wall_s: float, duration_s: float, rss_mb: float,
         largest_process_mb: float) -> dict:
    steps = metrics["solver"]["solves"]
    return {"aircraft": n, "transport": transport, "wall_s": wall_s, "real_time_factor": duration_s / wall_s,
            "ms_per_aircraft_step": wall_s / steps * 1e3 if steps else None, "collisions": metrics["collisions"],
            "missed_deadlines": metrics.get("missed_deadlines", 0), "peak_rss_mb": rss_mb,
            "largest_process_mb": largest_process_mb,
            "solve_median_ms": metrics["solver"]["median_ms"], "solve_p99_ms": metrics["solver"]["p99_ms"]}


def bench_scale(source: Path, counts: list[int], duration_s: float, out_dir: Path, stream: TextIO,
                mavlink: bool = True) -> list[dict]:
    """Fly ``source`` grown to each of ``counts`` aircraft; returns (and writes) one row per (N, transport)."""
    from formation.run.inprocess import fly_inprocess
    from formation.run.over_mavlink import fly_mavlink
    from formation.scenario import load_scenario

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for n in counts:
        path = scaled_scenario_file(source, n, duration_s, out_dir)
        scenario = load_scenario(path).with_overrides(plant="kinematic")
        start = time.perf_counter()
        result = fly_inprocess(scenario)
        peak = _self_peak_rss_mb()
        rows.append(_row(n, "inprocess", result.metrics, time.perf_counter() - start, duration_s, peak, peak))
        _say(rows[-1], stream)
        if mavlink:
            start = time.perf_counter()
            with MemorySampler() as memory:
                result = fly_mavlink(scenario, out_dir / f"work_{n}")
            rows.append(_row(n, "mavlink", result.metrics, time.perf_counter() - start, duration_s, memory.total_mb,
                             memory.child_mb))
            _say(rows[-1], stream)
    (out_dir / "scale.json").write_text(json.dumps({"source": str(source), "duration_s": duration_s, "rows": rows},
                                                   indent=2) + "\n", encoding="utf-8")
    (out_dir / "scale.md").write_text(scale_table(rows), encoding="utf-8")
    _plot(rows, out_dir / "scale.png", f"{source.stem} grown to N aircraft, {duration_s:g} s, kinematic")
    print(scale_table(rows), file=stream, flush=True)
    return rows


def _say(row: dict, stream: TextIO) -> None:
    print(f"  {row['aircraft']:3d} aircraft, {row['transport']:9s}: {row['wall_s']:7.1f} s wall, "
          f"{row['real_time_factor']:5.1f}x real time, {row['ms_per_aircraft_step']:.2f} ms per aircraft-step, "
          f"collisions {row['collisions']}, missed deadlines {row['missed_deadlines']}", file=stream, flush=True)


def scale_table(rows: list[dict]) -> str:
    """scale.md: one row per (N, transport)."""
    lines = ["| aircraft | transport | wall (s) | x real time | ms per aircraft-step | solve median / p99 (ms) "
             "| collisions | missed deadlines | peak memory, all (PSS, MB) | largest process (RSS, MB) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['aircraft']} | {r['transport']} | {r['wall_s']:.1f} | {r['real_time_factor']:.1f} | "
                     f"{r['ms_per_aircraft_step']:.2f} | {format_metric(r['solve_median_ms'])} / "
                     f"{format_metric(r['solve_p99_ms'])} | {r['collisions']} | {r['missed_deadlines']} | "
                     f"{r['peak_rss_mb']:.0f} | {r['largest_process_mb']:.0f} |")
    return "\n".join(lines) + "\n"


def _plot(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for transport in ("inprocess", "mavlink"):
        mine = [r for r in rows if r["transport"] == transport]
        if not mine:
            continue
        n = [r["aircraft"] for r in mine]
        axes[0].plot(n, [r["wall_s"] for r in mine], "o-", label=transport)
        axes[1].plot(n, [r["ms_per_aircraft_step"] for r in mine], "o-", label=transport)
    axes[0].set_ylabel("wall time (s)")
    axes[1].set_ylabel("wall time per aircraft-step (ms)")
    for ax in axes:
        ax.set_xlabel("aircraft")
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
