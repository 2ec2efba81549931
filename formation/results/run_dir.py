"""Write the run directory of RESULTS.md: metrics.json, trajectory.csv and the four plots.

Everything is written into a temporary sibling directory first and moved into place at the
end, so a failed run never leaves a half-written output directory.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import tempfile
from pathlib import Path

from formation.results.plots import write_plots
from formation.results.record import TRAJECTORY_COLUMNS, RunRecord
from formation.scenario import Scenario

__all__ = ["write_run_dir"]


def write_run_dir(out_dir: Path, scenario: Scenario | None, record: RunRecord, metrics: dict,
                  tlog_dir: Path | None = None, parallel_plots: bool = False) -> Path:
    """Write the run directory; ``tlog_dir`` (a MAVLink run's tlogs) is moved in as ``tlogs/``; ``parallel_plots``
    as ``write_plots``' ``parallel``."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        (staging / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        with open(staging / "trajectory.csv", "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(TRAJECTORY_COLUMNS)
            for row in record.rows():
                writer.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in row])
        if scenario is not None:
            safety, limits = scenario.nmpc.safety, scenario.nmpc.limits
            write_plots(
                staging,
                record,
                [(o.north_m, o.east_m, o.radius_m) for o in scenario.obstacles],
                collision_distance_m=2 * safety.collision_radius_m,
                protected_distance_m=2 * safety.protected_radius_m,
                title=f"{scenario.name} (seed {metrics['seed']}, {scenario.nmpc.penalty} penalty, {scenario.plant_spec})",
                command_limits=(limits.speed_min_m_s, limits.speed_max_m_s, math.degrees(limits.roll_max_rad)),
                parallel=parallel_plots,
            )
        else:  # a log flown without a scenario: no obstacles, no slots (errors are zero), Table 1's lines
            write_plots(staging, record, [], collision_distance_m=40.0, protected_distance_m=400.0,
                        title=f"{metrics.get('scenario', 'tlog')} (no scenario)", parallel=parallel_plots)
        if out_dir.exists():
            shutil.rmtree(out_dir)
        staging.rename(out_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if tlog_dir is not None:  # last: if anything above failed, the tlogs are still where they were
        shutil.move(str(tlog_dir), str(out_dir / "tlogs"))
    return out_dir
