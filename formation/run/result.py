"""The result of flying a scenario, whatever the transport, or why it failed."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from formation.results.record import RunRecord
from formation.results.truth import TruthSummary

__all__ = ["RunResult", "RunFailure"]


@dataclass(frozen=True)
class RunResult:
    """What was flown (the record), its metrics.json, and what the world's truth saw."""

    record: RunRecord
    """Per control step and vehicle: states, commands, desired positions, solver status."""
    metrics: dict
    """metrics.json of ../shared/RESULTS.md."""
    truth: TruthSummary
    """Separations and conflicts at the plant's fine steps."""
    work_dir: Path | None = None
    """Over MAVLink: where the tlogs, truth.json and the processes' logs were written."""
    lost_agents: tuple[str, ...] = ()
    """Over MAVLink with ``tolerate_agent_loss``: each agent that died, as "agent 2 (exit status -9: ...)"."""


class RunFailure(RuntimeError):
    """A part of the run died or hung, or its logs are incomplete; the message names which one and why."""
