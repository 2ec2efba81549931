"""Parameters of one vehicle's NMPC, as frozen dataclasses validated on construction.

Each check lives here, in ``__post_init__``, and nowhere else: a refused value raises
``SettingError``, a ``ValueError`` that names the field, its value and the reason, so that
a scenario file's reader can report the same check against its own key.

Costs are evaluated with lengths in km (``length_scale_m``), the paper's own unit, so that
its weights a = b = 1000 keep their meaning; speeds are scaled by ``speed_scale_m_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controller.solvers import SOLVERS
from mission.setting_error import SettingError, check_above, check_choice, check_integer, check_non_negative, check_positive

__all__ = ["CommandLimits", "CostWeights", "SafetySettings", "ModelErrorSettings", "NmpcSettings", "PENALTY_MODES",
           "MAX_HORIZON_STEPS"]

PENALTY_MODES = ("safe", "smooth", "paper")
MAX_HORIZON_STEPS = 25
"""N at most: N + 1 predicted points must fit one neighbour message (27 points, ``agent/prediction_message.py``)."""


@dataclass(frozen=True)
class CommandLimits:
    """Table 1: bounds of the commands and of their rates (hard constraints)."""

    speed_min_m_s: float = 100.0
    """Lowest airspeed command v_c."""
    speed_max_m_s: float = 200.0
    """Highest airspeed command v_c."""
    roll_max_rad: float = math.radians(30.0)
    """Largest roll command |roll_c| (30 deg); below pi/2."""
    speed_rate_max_m_s2: float = 20.0
    """|dv_c/dt| bound (the table prints m/s)."""
    roll_rate_max_rad_s: float = math.radians(20.0)
    """|droll_c/dt| bound (20 deg/s)."""

    def __post_init__(self) -> None:
        check_positive(self, "speed_min_m_s", "speed_max_m_s", "roll_max_rad", "speed_rate_max_m_s2", "roll_rate_max_rad_s")
        if self.speed_min_m_s >= self.speed_max_m_s:
            raise SettingError("CommandLimits", "speed_min_m_s", self.speed_min_m_s,
                               f"must be below {{0}} = {self.speed_max_m_s}", ("speed_max_m_s",))
        if self.roll_max_rad >= math.pi / 2:
            raise SettingError("CommandLimits", "roll_max_rad", self.roll_max_rad, "must be below pi/2 (90 deg)")

    def clip(self, airspeed_m_s: float, roll_rad: float) -> np.ndarray:
        """[airspeed, roll] inside the bounds (not the rate limits): e.g. the command taken as in force at the start."""
        return np.array([np.clip(airspeed_m_s, self.speed_min_m_s, self.speed_max_m_s),
                         np.clip(roll_rad, -self.roll_max_rad, self.roll_max_rad)])


@dataclass(frozen=True)
class CostWeights:
    """Q, P and Q_N of eq. (3.2), on scaled errors (lengths / L, speeds / V); each >= 0."""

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
    speed_command_change: float = 0.5
    """Weight on ((v_c(k) - v_c(k-1)) / V)^2, from the last applied command on: damps the speed command
    against a lagging, overshooting speed loop (JSBSim A-4: 42 m/s peak to peak after rendezvous
    without it, 19 m/s with 0.5)."""
    terminal_position: float = 20.0
    """Q_N: weight on the squared position error at the end of the horizon."""
    lookahead_position: float = 20.0
    """Q_N: weight on the error predicted ``lookahead_s`` past the horizon (a cost-to-go)."""
    lookahead_s: float = 8.0
    """How far past the horizon the terminal cost extrapolates both the UAV and its slot."""

    def __post_init__(self) -> None:
        check_non_negative(self, "position", "heading", "speed", "speed_command", "roll_command", "speed_command_change",
                           "terminal_position",
                           "lookahead_position", "lookahead_s")


@dataclass(frozen=True)
class SafetySettings:
    """Safety zones and penalty weights of Sections 3.2-3.3 (PAPER_NOTES "Safety zones")."""

    collision_radius_m: float = 20.0
    """d_M: two UAVs collide when closer than 2 d_M."""
    protected_radius_m: float = 200.0
    """d_D: avoidance is considered when two UAVs are closer than 2 d_D; exceeds d_M."""
    obstacle_check_distance_m: float = 2000.0
    """l_D: obstacles closer than this to the UAV are checked; exceeds l_M."""
    obstacle_clearance_m: float = 100.0
    """l_M: the wanted minimum clearance to an obstacle's circle."""
    obstacle_weight: float = 1000.0
    """a of eq. (3.3)."""
    collision_weight: float = 1000.0
    """b of eq. (3.6)."""
    obstacle_lookahead_margin_m: float = 250.0
    """Smooth mode: the straight-course closest approach l^sp is kept above l_M plus this (>= 0)."""
    obstacle_lookahead_s: float = 30.0
    """Smooth mode: an obstacle whose closest approach lies less than this many seconds of
    flight ahead is avoided even beyond l_D (the horizon is too short to see it, PAPER_NOTES); >= 0."""
    collision_lookahead_s: float = 20.0
    """Safe mode: a pair whose closest approach under constant velocity lies less than this many
    seconds ahead and closer than 2 d_D is avoided already (the horizon is too short, PAPER_NOTES); >= 0."""
    emergency_lookahead_s: float = 6.0
    """Safe mode: a pair whose closest approach is closer than 0.75 d_D and less than this many seconds
    ahead is avoided by both UAVs, the one with priority too (a last resort; 0 switches it off; >= 0)."""
    encounter_radius_d_d: float = 6.0
    """Safe mode: a pair closer than this many d_D (or in conflict by the look-ahead) keeps the
    order it had when the conflict began (the priority's hysteresis); at least 2."""

    def __post_init__(self) -> None:
        check_positive(self, "collision_radius_m", "protected_radius_m", "obstacle_check_distance_m", "obstacle_clearance_m",
                       "obstacle_weight", "collision_weight")
        check_non_negative(self, "obstacle_lookahead_margin_m", "obstacle_lookahead_s", "collision_lookahead_s",
                           "emergency_lookahead_s")
        check_above(self, "protected_radius_m", "collision_radius_m")
        check_above(self, "obstacle_check_distance_m", "obstacle_clearance_m")
        if not self.encounter_radius_d_d >= 2:
            raise SettingError("SafetySettings", "encounter_radius_d_d", self.encounter_radius_d_d,
                               "must be at least 2 (the protected zones' diameter)")

    @property
    def encounter_radius_m(self) -> float:
        """The encounter radius in metres."""
        return self.encounter_radius_d_d * self.protected_radius_m


@dataclass(frozen=True)
class ModelErrorSettings:
    """Whether and how the NMPC learns what its model gets wrong (``controller.model_error``)."""

    enabled: bool = False
    """Off: the model is eq. (2.1) as written; on: ``controller.model_error`` fits the turn efficiency
    in flight and the model flies with it."""
    fit_speed: bool = False
    """Also fit the airspeed loop's lag and steady offset (with ``enabled``). Off by default: on the JSBSim
    A-4 the fitted lag (8-15 s, the response to small command changes) set the airspeed command oscillating
    (docs/model_error.md)."""
    memory_s: float = 60.0
    """Time constant of the fit's exponential forgetting."""
    prior_samples: float = 20.0
    """Weight of the nominal model, in samples of a typical manoeuvre (a 10 deg banked turn, a 5 m/s speed step)."""

    def __post_init__(self) -> None:
        for name in ("enabled", "fit_speed"):
            if not isinstance(getattr(self, name), bool):
                raise SettingError("ModelErrorSettings", name, getattr(self, name), "must be true or false")
        check_positive(self, "memory_s", "prior_samples")


@dataclass(frozen=True)
class NmpcSettings:
    """Everything one vehicle's NMPC needs besides the mission it flies."""

    horizon_steps: int = 5
    """N: the prediction horizon, in samples (an integer >= 1)."""
    sample_time_s: float = 0.5
    """Ts: the control period."""
    alpha_v_s: float = 3.2
    """alpha_v: time constant of the inner airspeed loop (2.1), as the model assumes it."""
    alpha_roll_s: float = 0.6
    """alpha_gamma: time constant of the inner roll loop (2.1), as the model assumes it."""
    limits: CommandLimits = field(default_factory=CommandLimits)
    """Table 1's bounds of the commands and their rates."""
    weights: CostWeights = field(default_factory=CostWeights)
    """The tracking cost's weights (3.2)."""
    safety: SafetySettings = field(default_factory=SafetySettings)
    """Collision and obstacle zones and penalties (3.3)-(3.6)."""
    model_error: ModelErrorSettings = field(default_factory=ModelErrorSettings)
    """The in-flight estimate of the model's errors (offset-free tracking), off by default."""
    penalty: str = "safe"
    """The collision and obstacle rules, one of ``PENALTY_MODES``:

    * ``safe``: the smooth one-sided penalties, the priority both sides of a pair agree on
      (``controller.encounters``) and the closest-point-of-approach look-ahead for pairs;
    * ``smooth``: the smooth penalties with the paper's priority rule and no pair look-ahead
      (the default before issue 11, kept for comparison);
    * ``paper``: eqs. (3.3) and (3.6) and the priority rule as written."""
    solver: str = "sqpmethod"
    """The NLP solver, one of ``controller.solvers.SOLVERS``."""
    max_neighbours: int = 4
    """How many neighbours the problem has room for (an integer >= 0)."""
    neighbour_timeout_s: float = 3.0
    """Neighbour predictions older than this are dropped."""
    length_scale_m: float = 1000.0
    """L: lengths in the cost are divided by this (km, the paper's unit)."""
    speed_scale_m_s: float = 100.0
    """V: speeds in the cost are divided by this."""
    model_substeps: int = 2
    """RK4 steps of the model per sample (an integer >= 1)."""
    priority_lag_steps: int = 3
    """``safe``: both UAVs of a pair compare their predictions of stamp t - lag Ts (>= the largest
    delivery delay in steps, d_max + 1; an integer >= 1)."""
    reinit_after_failures: int = 3
    """After this many failed solves in a row the fallback is a fresh plan, not the frozen shifted one (>= 1)."""
    compiled: bool = True
    """Load the NLP's Functions as compiled C when the controller is given a compiler (``controller.native``;
    the agent and the runs give one when a C compiler is found): the same numbers, a solve about three times
    faster. False: casadi's interpreter."""
    solver_stats: bool = False
    """Read the solver's statistics after every solve (``NmpcStep.iterations``). False: sqpmethod's are read only
    after a solve that did not succeed (one that did has the status ``Solve_Succeeded`` and iterations -1; casadi
    raises on the others, ``controller.solvers.QUIET_SUCCESS``): turning casadi's 35 statistics into a Python dict
    took 30-45 us, a tenth of the NMPC step. The other solvers' are always read. The same numbers either way."""

    def __post_init__(self) -> None:
        check_integer(self, "horizon_steps", 1, symbol="N")
        if self.horizon_steps > MAX_HORIZON_STEPS:
            raise SettingError("NmpcSettings", "horizon_steps", self.horizon_steps,
                               f"must be at most {MAX_HORIZON_STEPS} (a prediction of N + 1 points must fit one "
                               "DEBUG_FLOAT_ARRAY message)")
        check_positive(self, "sample_time_s", "alpha_v_s", "alpha_roll_s")
        check_choice(self, "penalty", PENALTY_MODES)
        check_choice(self, "solver", SOLVERS)
        check_integer(self, "max_neighbours", 0)
        check_positive(self, "neighbour_timeout_s", "length_scale_m", "speed_scale_m_s")
        check_integer(self, "model_substeps", 1)
        rk4_step = self.sample_time_s / self.model_substeps
        for name in ("alpha_v_s", "alpha_roll_s"):  # RK4 is stable for h / alpha below 2.78
            if getattr(self, name) < rk4_step / 2.5:
                raise SettingError("NmpcSettings", name, getattr(self, name),
                                   f"must be at least {{0}} / {{1}} / 2.5 = {rk4_step / 2.5:g} s: the model's RK4 step "
                                   "is unstable for a faster loop (raise the substeps)", ("sample_time_s", "model_substeps"))
        check_integer(self, "reinit_after_failures", 1)
        check_integer(self, "priority_lag_steps", 1)
        for name in ("compiled", "solver_stats"):
            if not isinstance(getattr(self, name), bool):
                raise SettingError("NmpcSettings", name, getattr(self, name), "must be true or false")

    @property
    def speed_step_max_m_s(self) -> float:
        """|v_c(k) - v_c(k-1)| bound: the rate limit over one sample."""
        return self.limits.speed_rate_max_m_s2 * self.sample_time_s

    @property
    def roll_step_max_rad(self) -> float:
        """|roll_c(k) - roll_c(k-1)| bound: the rate limit over one sample."""
        return self.limits.roll_rate_max_rad_s * self.sample_time_s
