"""The picture of an airframe identification: each step response against its first-order fit."""

from __future__ import annotations

import math
from pathlib import Path

from formation.identify.airframe import PAPER_ALPHA_ROLL_S, PAPER_ALPHA_V_S, AirframeIdentification
from formation.identify.first_order_fit import simulate_first_order
from formation.results.plots import pyplot, save_figure

__all__ = ["write_identification_plot"]


def write_identification_plot(out_dir: Path, ident: AirframeIdentification) -> Path:
    """Write ``step_response.png`` into ``out_dir``: flown, fitted and paper responses; return its path."""
    plt = pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 1, figsize=(8, 7))
    for ax, step, fit, paper, scale, unit, name in (
        (axes[0], ident.roll, ident.roll_fit, PAPER_ALPHA_ROLL_S, math.degrees(1), "deg", "roll"),
        (axes[1], ident.airspeed, ident.airspeed_fit, PAPER_ALPHA_V_S, 1.0, "m/s", "airspeed"),
    ):
        t = step.time_s
        dt = float(t[1] - t[0])
        ax.plot(t, step.command * scale, "k--", lw=1.0, label="command")
        ax.plot(t, step.response * scale, lw=1.5, label=f"JSBSim {ident.airframe.model}")
        ax.plot(t, simulate_first_order(step.command, step.response[0], dt, fit.tau_s) * scale, lw=1.0,
                label=f"fit: tau = {fit.tau_s:.2f} s")
        ax.plot(t, simulate_first_order(step.command, step.response[0], dt, paper) * scale, lw=1.0, ls=":",
                label=f"paper: tau = {paper:g} s")
        ax.set_ylabel(f"{name} ({unit})")
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0].set_title(f"{ident.airframe.spec} at {ident.airspeed_m_s:g} m/s, {ident.altitude_m:g} m: inner-loop steps")
    fig.tight_layout()
    path = out_dir / "step_response.png"
    save_figure(fig, path)
    return path
