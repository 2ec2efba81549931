"""Parameters of one vehicle's NMPC, as frozen dataclasses validated on construction.

Costs are evaluated with lengths in km (``length_scale_m``), the paper's own unit, so that
its weights a = b = 1000 keep their meaning; speeds are scaled by ``speed_scale_m_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["CommandLimits", "CostWeights", "SafetySettings", "NmpcSettings", "PENALTY_MODES"]

PENALTY_MODES = ("smooth", "paper")


def _positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{owner}.{name} must be a finite number > 0, got {value!r}")


def _non_negative(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{owner}.{name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class CommandLimits:
    """Table 1: bounds of the commands and of their rates (hard constraints)."""

    speed_min_m_s: float = 100.0
    speed_max_m_s: float = 200.0
    roll_max_rad: float = math.radians(30.0)
    speed_rate_max_m_s2: float = 20.0
    roll_rate_max_rad_s: float = math.radians(20.0)

    def __post_init__(self) -> None:
        _positive(
            "CommandLimits",
            speed_min_m_s=self.speed_min_m_s,
            speed_max_m_s=self.speed_max_m_s,
            roll_max_rad=self.roll_max_rad,
            speed_rate_max_m_s2=self.speed_rate_max_m_s2,
            roll_rate_max_rad_s=self.roll_rate_max_rad_s,
        )
        if self.speed_min_m_s >= self.speed_max_m_s:
            raise ValueError(
                f"CommandLimits.speed_min_m_s={self.speed_min_m_s} must be below speed_max_m_s={self.speed_max_m_s}"
            )
        if self.roll_max_rad >= math.pi / 2:
            raise ValueError(f"CommandLimits.roll_max_rad={self.roll_max_rad} must be below pi/2")


@dataclass(frozen=True)
class CostWeights:
    """Q, P and Q_N of eq. (3.2), on scaled errors (lengths / L, speeds / V)."""

    position: float = 10.0
    """Q: stage weight on the squared position error (km^2)."""
    heading: float = 0.2
    """Q: stage weight on 1 - cos(psi - psi_d) (wrap-free heading error)."""
    speed: float = 0.05
    """Q: stage weight on ((v - v_d) / V)^2."""
    speed_command: float = 0.05
    """P: weight on ((v_c - v_d) / V)^2."""
    roll_command: float = 0.05
    """P: weight on (roll_c - roll_d)^2, roll_d the slot's coordinated-turn roll."""
    terminal_position: float = 20.0
    """Q_N: weight on the squared position error at the end of the horizon."""
    lookahead_position: float = 20.0
    """Q_N: weight on the error predicted ``lookahead_s`` past the horizon (a cost-to-go)."""
    lookahead_s: float = 8.0
    """How far past the horizon the terminal cost extrapolates both the UAV and its slot."""

    def __post_init__(self) -> None:
        _non_negative(
            "CostWeights",
            position=self.position,
            heading=self.heading,
            speed=self.speed,
            speed_command=self.speed_command,
            roll_command=self.roll_command,
            terminal_position=self.terminal_position,
            lookahead_position=self.lookahead_position,
            lookahead_s=self.lookahead_s,
        )


@dataclass(frozen=True)
class SafetySettings:
    """Safety zones and penalty weights of Sections 3.2-3.3 (PAPER_NOTES "Safety zones")."""

    collision_radius_m: float = 20.0
    """d_M: two UAVs collide when closer than 2 d_M."""
    protected_radius_m: float = 200.0
    """d_D: avoidance is considered when two UAVs are closer than 2 d_D."""
    obstacle_check_distance_m: float = 2000.0
    """l_D: obstacles closer than this to the UAV are checked."""
    obstacle_clearance_m: float = 100.0
    """l_M: the wanted minimum clearance to an obstacle's circle."""
    obstacle_weight: float = 1000.0
    """a of eq. (3.3)."""
    collision_weight: float = 1000.0
    """b of eq. (3.6)."""
    obstacle_lookahead_margin_m: float = 250.0
    """Smooth mode: the straight-course closest approach l^sp is kept above l_M plus this."""
    obstacle_lookahead_s: float = 30.0
    """Smooth mode: an obstacle whose closest approach lies less than this many seconds of
    flight ahead is avoided even beyond l_D (the horizon is too short to see it, PAPER_NOTES)."""

    def __post_init__(self) -> None:
        _positive(
            "SafetySettings",
            collision_radius_m=self.collision_radius_m,
            protected_radius_m=self.protected_radius_m,
            obstacle_check_distance_m=self.obstacle_check_distance_m,
            obstacle_clearance_m=self.obstacle_clearance_m,
            obstacle_weight=self.obstacle_weight,
            collision_weight=self.collision_weight,
        )
        _non_negative(
            "SafetySettings",
            obstacle_lookahead_margin_m=self.obstacle_lookahead_margin_m,
            obstacle_lookahead_s=self.obstacle_lookahead_s,
        )
        if self.protected_radius_m <= self.collision_radius_m:
            raise ValueError(
                f"SafetySettings.protected_radius_m={self.protected_radius_m} must exceed "
                f"collision_radius_m={self.collision_radius_m}"
            )
        if self.obstacle_check_distance_m <= self.obstacle_clearance_m:
            raise ValueError(
                f"SafetySettings.obstacle_check_distance_m={self.obstacle_check_distance_m} must exceed "
                f"obstacle_clearance_m={self.obstacle_clearance_m}"
            )


@dataclass(frozen=True)
class NmpcSettings:
    """Everything one vehicle's NMPC needs besides the mission it flies."""

    horizon_steps: int = 5
    sample_time_s: float = 0.5
    alpha_v_s: float = 3.2
    alpha_roll_s: float = 0.6
    limits: CommandLimits = field(default_factory=CommandLimits)
    weights: CostWeights = field(default_factory=CostWeights)
    safety: SafetySettings = field(default_factory=SafetySettings)
    penalty: str = "smooth"
    solver: str = "sqpmethod"
    max_neighbours: int = 4
    neighbour_timeout_s: float = 3.0
    length_scale_m: float = 1000.0
    speed_scale_m_s: float = 100.0
    model_substeps: int = 2

    def __post_init__(self) -> None:
        if not isinstance(self.horizon_steps, int) or self.horizon_steps < 1:
            raise ValueError(f"NmpcSettings.horizon_steps must be an integer >= 1, got {self.horizon_steps!r}")
        if not isinstance(self.max_neighbours, int) or self.max_neighbours < 0:
            raise ValueError(f"NmpcSettings.max_neighbours must be an integer >= 0, got {self.max_neighbours!r}")
        if not isinstance(self.model_substeps, int) or self.model_substeps < 1:
            raise ValueError(f"NmpcSettings.model_substeps must be an integer >= 1, got {self.model_substeps!r}")
        _positive(
            "NmpcSettings",
            sample_time_s=self.sample_time_s,
            alpha_v_s=self.alpha_v_s,
            alpha_roll_s=self.alpha_roll_s,
            neighbour_timeout_s=self.neighbour_timeout_s,
            length_scale_m=self.length_scale_m,
            speed_scale_m_s=self.speed_scale_m_s,
        )
        if self.penalty not in PENALTY_MODES:
            raise ValueError(f"NmpcSettings.penalty must be one of {PENALTY_MODES}, got {self.penalty!r}")

    @property
    def speed_step_max_m_s(self) -> float:
        """|v_c(k) - v_c(k-1)| bound: the rate limit over one sample."""
        return self.limits.speed_rate_max_m_s2 * self.sample_time_s

    @property
    def roll_step_max_rad(self) -> float:
        return self.limits.roll_rate_max_rad_s * self.sample_time_s
