"""The four figures of a run directory (RESULTS.md), drawn from one RunRecord.

trajectories.png (paper Fig. 4/8), controls.png (Fig. 5/9), distance_error.png
(Fig. 6/10) and separation.png (Fig. 7/11). The record is NED: state[..., 0] is north
and state[..., 1] is east, so maps put east on the horizontal axis and north on the
vertical one. Matplotlib is imported inside ``write_plots`` with the Agg backend, so
importing this module touches no plotting state.
"""

from __future__ import annotations

import itertools
import os
import pathlib
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from formation.results.metrics import RENDEZVOUS_ERROR_M
from formation.results.record import RunRecord

__all__ = ["write_plots", "PLOT_NAMES", "pyplot", "save_figure"]

PLOT_NAMES = ("trajectories.png", "controls.png", "distance_error.png", "separation.png")
"""The files ``write_plots`` writes, in order."""

TABLE1_LIMITS = (100.0, 200.0, 30.0)  # Table 1: airspeed bounds (m/s) and roll bound (deg)
ARROW_PERIOD_S = 25.0
DPI = 110
LEGEND_INSIDE_MAX = 11  # legend entries drawn inside the axes; more go beside them
CLOSEST_PAIRS = 8      # pairs named on separation.png when there are too many to name all
MARGINS_IN = (0.85, 0.2, 0.55, 0.35)
"""The figures' margins in inches (left, right, bottom, top): room for the tick labels, axis labels and title, fixed
(matplotlib's constrained layout measured every text of a figure twice to find them: 40 % of its drawing time)."""


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (files only, no display), imported on first use."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


PNG_COMPRESS_LEVEL = 1
"""zlib's level for the PNGs: the same pixels as the default 6, 15 % larger files, half the encoding time (a figure
of the run directory 227 -> 179 ms to save)."""


def save_figure(fig, path: pathlib.Path) -> None:
    """Write ``fig`` as the PNG ``path`` at ``DPI`` dots per inch, and close it."""
    fig.savefig(path, dpi=DPI, format="png", pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    pyplot().close(fig)


def _label(record: RunRecord, v: int) -> str:
    """The name of vehicle index ``v`` on the plots: UAV1 for id 0."""
    return f"UAV{record.vehicle_ids[v] + 1}"


def _title(name: str, title: str) -> str:
    """A figure's title: its own ``name``, after the run's ``title`` if there is one."""
    return f"{title}: {name}" if title else name


def _default_focus(record: RunRecord) -> int:
    """The vehicle index with the most obstacle-avoidance steps (ties: the lowest)."""
    counts = np.asarray(record.obstacle_avoidance, dtype=bool).sum(axis=0)
    return int(np.argmax(counts)) if counts.size else 0   # argmax: ties -> lowest index


def _arrow_steps(time_s: np.ndarray) -> np.ndarray:
    """Step indices nearest to t0, t0 + 25 s, t0 + 50 s, ... within the run."""
    if time_s.size == 0:
        return np.zeros(0, dtype=int)
    targets = np.arange(time_s[0], time_s[-1] + 1e-9, ARROW_PERIOD_S)
    idx = np.clip(np.searchsorted(time_s, targets), 0, time_s.size - 1)
    return np.unique(idx)


def _trajectories(ax: Any, record: RunRecord, obstacles: Sequence[tuple[float, float, float]]) -> None:
    """The map (km): obstacles, each vehicle's path, its desired slot's path, its start and heading arrows."""
    from matplotlib.patches import Circle

    north, east = record.state[:, :, 0] / 1e3, record.state[:, :, 1] / 1e3
    for n_m, e_m, r_m in obstacles:
        ax.add_patch(Circle((e_m / 1e3, n_m / 1e3), r_m / 1e3, color="tab:red", alpha=0.25, lw=0))
        ax.add_patch(Circle((e_m / 1e3, n_m / 1e3), r_m / 1e3, fill=False, color="tab:red", lw=0.8))
    # Arrow length: a fixed fraction of the drawing's extent, in km.
    pts_e = [east.ravel()] + [np.array([e - r, e + r]) / 1e3 for _, e, r in obstacles]
    pts_n = [north.ravel()] + [np.array([n - r, n + r]) / 1e3 for n, _, r in obstacles]
    span = max(np.ptp(np.concatenate(pts_e)), np.ptp(np.concatenate(pts_n)), 1e-3)
    arrow_km = 0.04 * span
    steps = _arrow_steps(np.asarray(record.time_s, dtype=float))
    for v in range(len(record.vehicle_ids)):
        color = f"C{v % 10}"
        ax.plot(east[:, v], north[:, v], color=color, lw=1.4, label=_label(record, v))
        ax.plot(record.desired_ne[:, v, 1] / 1e3, record.desired_ne[:, v, 0] / 1e3,
                color=color, lw=0.7, ls="--", alpha=0.8)
        ax.plot(east[0, v], north[0, v], "o", color=color, ms=6, mec="k", mew=0.6)
        ax.annotate(_label(record, v), (east[0, v], north[0, v]), xytext=(4, 4),
                    textcoords="offset points", fontsize=8, color=color)
        psi = record.state[steps, v, 2]
        ax.quiver(east[steps, v], north[steps, v], np.sin(psi) * arrow_km, np.cos(psi) * arrow_km,
                  color=color, angles="xy", scale_units="xy", scale=1.0, width=0.004, zorder=3)
    ax.plot([], [], "k--", lw=0.7, label="desired slot")
    ax.plot([], [], "ko", ms=5, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.grid(True, alpha=0.3)
    _legend(ax, _map_entries(len(record.vehicle_ids)), inside="best")


def _controls(axes: Any, record: RunRecord, v: int, limits: tuple[float, float, float]) -> None:
    """Vehicle ``v``'s airspeed and roll against their commands and bounds, and its distance error, on three axes."""
    t = record.time_s
    ax_v, ax_r, ax_e = axes
    ax_v.plot(t, record.command[:, v, 0], lw=1.0, label="airspeed command")
    ax_v.plot(t, record.state[:, v, 3], lw=1.0, label="airspeed")
    v_min, v_max, roll_max_deg = limits
    for b in (v_min, v_max):
        ax_v.axhline(b, color="k", ls=":", lw=1.0)
    ax_v.set_ylabel("airspeed (m/s)")
    ax_r.plot(t, np.degrees(record.command[:, v, 1]), lw=1.0, label="roll command")
    ax_r.plot(t, np.degrees(record.state[:, v, 4]), lw=1.0, label="roll")
    for b in (-roll_max_deg, roll_max_deg):
        ax_r.axhline(b, color="k", ls=":", lw=1.0)
    ax_r.set_ylabel("roll (deg)")
    ax_e.plot(t, record.distance_error_m[:, v], lw=1.0, color="C2", label="distance error")
    ax_e.set_ylabel("distance error (m)")
    ax_e.set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)


def _legend(ax: Any, entries: int, inside: str = "upper right") -> None:
    """A legend that stays readable: inside (at ``inside``) for a few entries, in columns beside the axes for many."""
    if entries <= LEGEND_INSIDE_MAX:
        ax.legend(loc=inside, fontsize=8)
    else:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, ncol=_legend_columns(entries),
                  borderaxespad=0.0)


def _legend_columns(entries: int) -> int:
    """Columns of a legend of ``entries`` beside the axes: 25 entries a column."""
    return 1 + entries // 25


def _room_beside(entries: int) -> float:
    """Inches a figure is widened by for its legend of ``entries`` (none when the legend goes inside the axes): the
    separation's longest label, or 0.8 inch a column of aircraft."""
    return 0.0 if entries <= LEGEND_INSIDE_MAX else max(2.5, 0.3 + 0.8 * _legend_columns(entries))


def _map_entries(vehicles: int) -> int:
    """The map's legend: each vehicle, the desired slot and the start."""
    return vehicles + 2


def _error_entries(vehicles: int) -> int:
    """The distance errors' legend: each vehicle and the rendezvous threshold."""
    return vehicles + 1


def _separation_entries(vehicles: int) -> int:
    """The separations' legend, as ``_legend`` counts it: the pairs (all of them up to ``LEGEND_INSIDE_MAX``, more
    go beside) and the two thresholds."""
    return min(vehicles * (vehicles - 1) // 2, LEGEND_INSIDE_MAX + 1) + 2


def _distance_errors(ax: Any, record: RunRecord) -> None:
    """Every vehicle's distance error against time, with the rendezvous threshold."""
    t, err = record.time_s, record.distance_error_m
    for v in range(len(record.vehicle_ids)):
        ax.plot(t, err[:, v], lw=1.0, label=_label(record, v))
    ax.axhline(RENDEZVOUS_ERROR_M, color="k", ls="--", lw=1.0, label=f"{RENDEZVOUS_ERROR_M:g} m")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("distance error (m)")
    ax.grid(True, alpha=0.3)
    _legend(ax, _error_entries(len(record.vehicle_ids)))


def _separations(ax: Any, record: RunRecord, collision_distance_m: float, protected_distance_m: float) -> None:
    """Every pair's separation; with many pairs, the closest ``CLOSEST_PAIRS`` in colour and the rest in grey."""
    t, ne = record.time_s, record.state[:, :, :2]
    pairs = list(itertools.combinations(range(len(record.vehicle_ids)), 2))
    distances = [np.linalg.norm(ne[:, i] - ne[:, j], axis=1) for i, j in pairs]
    labelled = set(range(len(pairs)))
    if len(pairs) > LEGEND_INSIDE_MAX:
        labelled = set(np.argsort([d.min() if d.size else np.inf for d in distances], kind="stable")[:CLOSEST_PAIRS])
        ax.plot([], [], color="0.75", lw=0.6, label=f"the other {len(pairs) - len(labelled)} pairs")
    for n, ((i, j), dist) in enumerate(zip(pairs, distances)):
        if n in labelled:
            ax.plot(t, dist, lw=1.0, label=f"{_label(record, i)}-{_label(record, j)}", zorder=2)
        else:
            ax.plot(t, dist, lw=0.6, color="0.75", zorder=1)
    ax.axhline(collision_distance_m, color="k", ls="--", lw=1.2,
               label=f"2 d_M = {collision_distance_m:g} m (collision)")
    ax.axhline(protected_distance_m, color="0.45", ls="-.", lw=1.2,
               label=f"2 d_D = {protected_distance_m:g} m (protected)")
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("separation (m)")
    ax.grid(True, alpha=0.3)
    _legend(ax, _separation_entries(len(record.vehicle_ids)))


def _focus_index(record: RunRecord, focus_vehicle: int | None) -> int:
    """The vehicle index of controls.png: ``focus_vehicle`` or the default; ValueError if out of range or no vehicle."""
    n_vehicles = len(record.vehicle_ids)
    if n_vehicles == 0:
        raise ValueError("record has no vehicles to plot")
    if focus_vehicle is None:
        return _default_focus(record)
    if not 0 <= focus_vehicle < n_vehicles:
        raise ValueError(
            f"focus_vehicle={focus_vehicle} out of range: the record has {n_vehicles} "
            f"vehicles, so it must be an index in 0..{n_vehicles - 1}"
        )
    return int(focus_vehicle)


def write_plots(
    out_dir: pathlib.Path,
    record: RunRecord,
    obstacles: Sequence[tuple[float, float, float]],
    *,
    collision_distance_m: float,
    protected_distance_m: float,
    focus_vehicle: int | None = None,
    title: str = "",
    command_limits: tuple[float, float, float] = TABLE1_LIMITS,
    parallel: bool = False,
) -> list[pathlib.Path]:
    """Write the four PNGs of RESULTS.md into ``out_dir`` and return their paths.

    ``obstacles`` are (north_m, east_m, radius_m). ``focus_vehicle`` is an index into
    the record's vehicle axis (not a vehicle id) choosing the vehicle of controls.png;
    by default the one with the most obstacle-avoidance steps (ties: lowest index).
    ``collision_distance_m`` (2 d_M) and ``protected_distance_m`` (2 d_D) are drawn on
    separation.png. ``command_limits`` (airspeed min, max in m/s, roll max in deg) are drawn
    on controls.png. Legends of many aircraft go beside the axes instead of over them (the figure
    is wider by the legend's room). With ``parallel``, half of the figures
    are drawn in a forked process meanwhile (the same files; on 2 cores paper_arrow's 0.69 ->
    0.43-0.54 s, arrow20's 1.0-1.1 -> 0.60-0.68 s): for a
    command's main thread, not for a process whose other threads may hold locks.
    """
    focus = _focus_index(record, focus_vehicle)
    plt = pyplot()
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / name for name in PLOT_NAMES]
    vehicles = len(record.vehicle_ids)

    def draw(path: pathlib.Path, size: tuple[float, float], name: str, plot, rows: int = 1, entries: int = 0) -> None:
        """One figure of ``rows`` axes (inches ``size``, wider by the room of a legend of ``entries`` beside them),
        drawn by ``plot(axes)``."""
        wide = _room_beside(entries)
        width, height = size[0] + wide, size[1]
        fig, axes = plt.subplots(rows, 1, sharex=rows > 1, figsize=(width, height))
        fig.subplots_adjust(left=MARGINS_IN[0] / width, right=1.0 - (MARGINS_IN[1] + wide) / width,
                            bottom=MARGINS_IN[2] / height, top=1.0 - MARGINS_IN[3] / height, hspace=0.15)
        plot(axes)
        (axes[0] if rows > 1 else axes).set_title(_title(name, title))
        save_figure(fig, path)

    figures = [
        lambda: draw(paths[0], (8, 7), "trajectories (arrows every 25 s)", lambda ax: _trajectories(ax, record, obstacles),
                     entries=_map_entries(vehicles)),
        lambda: draw(paths[1], (8, 8), f"commands and tracking of {_label(record, focus)}",
                     lambda axes: _controls(axes, record, focus, command_limits), rows=3),
        lambda: draw(paths[2], (8, 4.5), "distance error", lambda ax: _distance_errors(ax, record),
                     entries=_error_entries(vehicles)),
        lambda: draw(paths[3], (8, 4.5), "pairwise separation",
                     lambda ax: _separations(ax, record, collision_distance_m, protected_distance_m),
                     entries=_separation_entries(vehicles)),
    ]
    if parallel:
        _draw_in_two_processes(figures)
    else:
        for figure in figures:
            figure()
    return paths


def _draw_in_two_processes(figures: list) -> None:
    """Call the ``figures`` (each draws and saves one), every other one in a forked process; if that process fails,
    its figures are drawn here after all. Where the platform does not fork, all are drawn here."""
    if not hasattr(os, "fork") or len(figures) < 2:
        for figure in figures:
            figure()
        return
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: its figures, then out without any of the parent's clean-up
        status = 1
        try:
            for figure in figures[1::2]:
                figure()
            status = 0
        finally:
            os._exit(status)
    try:
        for figure in figures[0::2]:
            figure()
    finally:
        _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        for figure in figures[1::2]:
            figure()
