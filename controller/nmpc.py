"""One vehicle's NMPC, eqs. (3.1), (3.2), (3.9), (3.10), with the penalties (3.3) and (3.6).

The NLP is built once per vehicle (:mod:`controller.problem`) and warm-started from the
shifted previous solution. What changes from step to step (the state, the last applied
command, the slot's track, the obstacle and neighbour switches, the neighbours' aligned
predictions) enters as the parameter vector.

Solver outcomes (``NmpcStep.outcome``): ``solved`` (converged), ``iterate`` (the solver stopped
on its iteration limit or on a tiny step, and its last iterate is primal-feasible: the
rate limits and bounds hold, the cost is finite; it is used as a solution: such iterates
have usually converged to 6-7 digits in the cost, and with sqp-rti every step ends so), or
``failed`` (infeasible, NaN, or any other status). A failed
solve is never hidden: it is counted and the command falls back to the shifted previous
plan, which satisfies the bounds and the rate limits by construction because it was
feasible when it was made. After ``reinit_after_failures`` failures in a row the fallback
is a fresh plan instead, a rate-limited ramp from the last command to the slot's own
command, and the warm start begins again from it (``NmpcStep.reinitialised``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from controller.air_track import air_relative_track
from controller.avoidance import NeighbourAvoidance
from controller.bound_function import BoundFunction
from controller.encounters import EncounterRules
from controller.model_error import ModelCorrection, ModelErrorEstimator
from controller.neighbours import NeighbourPrediction
from controller.penalties import course_closest_approach
from controller.priority import PriorityKey, priority_key
from controller.problem import ProblemCache
from controller.settings import NmpcSettings
from controller.slot_track_memo import SlotTrackMemo
from controller.solvers import ITERATE_STATUSES, NOT_SUCCEEDED, without_qpoases_banner
from controller.state import StateLike, state_vector
from controller.vehicle_mission import VehicleMission

__all__ = ["NmpcStep", "FormationNmpc"]

_SOLVER_IN = ("x0", "p", "lbx", "ubx", "lbg", "ubg", "lam_x0", "lam_g0")
_SOLVER_OUT = ("x", "f", "g", "lam_x", "lam_g", "lam_p")


@dataclass(frozen=True)
class NmpcStep:
    """The outcome of one NMPC step."""

    command: np.ndarray
    """Applied [v_cmd_m_s, roll_cmd_rad]."""
    predicted_states: np.ndarray = field(repr=False)
    """(N + 1, 5): the state now and over the horizon under the planned commands."""
    planned_commands: np.ndarray = field(repr=False)
    """(N, 2): the plan whose first row is ``command``."""
    ok: bool
    """Whether the solver's result is used (``outcome`` solved or iterate; False: a fallback plan)."""
    status: str
    """The solver's return status."""
    outcome: str
    """``solved``, ``iterate`` (a feasible last iterate used) or ``failed`` (see the module's doc)."""
    failures_in_row: int
    """Failed solves in a row up to this step (0 when this one was used)."""
    reinitialised: bool
    """Whether this step's fallback was the fresh ramp plan after too many failures in a row."""
    solve_time_s: float
    """Wall time of the solver's call, by the controller's ``clock`` (NaN without one)."""
    iterations: int
    """Solver iterations (-1 if the solver does not say, or was not asked: ``NmpcSettings.solver_stats``)."""
    desired_ne: np.ndarray
    """(2,): the slot's [north_m, east_m] now."""
    distance_error_m: float
    """Distance from the aircraft to its slot now."""
    priority: PriorityKey
    """This vehicle's priority key at this step (Section 3.3)."""
    avoiding_obstacle: bool
    """Whether an obstacle penalty is switched on and acting."""
    avoiding_collision: bool
    """Whether this vehicle yields to at least one neighbour."""
    yielding_to: tuple[int, ...]
    """Ids of the neighbours whose predictions this vehicle avoids."""
    model_correction: ModelCorrection | None = None
    """The model's correction flown at this step (``controller.model_error``; None when it is off)."""

    @property
    def airspeed_cmd_m_s(self) -> float:
        """v_c: the airspeed command to apply."""
        return float(self.command[0])

    @property
    def roll_cmd_rad(self) -> float:
        """roll_c: the roll command to apply."""
        return float(self.command[1])


class FormationNmpc:
    """The distributed NMPC of one vehicle: build once, then ``step`` every Ts."""

    def __init__(self, settings: NmpcSettings, mission: VehicleMission, problems: ProblemCache | None = None,
                 clock: Callable[[], float] | None = None) -> None:
        """``problems``: where to take the NLP from (shared with other controllers, compiled if it has a compiler;
        None: built here, interpreted); ``clock`` (seconds, e.g. ``time.perf_counter``) times the solves
        (``NmpcStep.solve_time_s``; the controller reads no clock of its own)."""
        self.settings = settings
        self.mission = mission
        n = settings.horizon_steps
        self._n = n
        lim = settings.limits
        self._u_mid = np.array([(lim.speed_min_m_s + lim.speed_max_m_s) / 2, 0.0])
        self._u_half = np.array([(lim.speed_max_m_s - lim.speed_min_m_s) / 2, lim.roll_max_rad])
        self._step_max = np.array([settings.speed_step_max_m_s, settings.roll_step_max_rad])
        self._u_bounds = ((self._u_mid - self._u_half).tolist(), (self._u_mid + self._u_half).tolist(),
                          self._step_max.tolist())
        """Table 1's (lowest, highest, largest step) of [v, roll] as floats, for ``_project``."""
        self._n_obs = len(mission.obstacles)
        self._n_nb = settings.max_neighbours
        self._obstacle_list = [(float(o.north_m), float(o.east_m), float(o.radius_m)) for o in mission.obstacles]
        self._obstacle_block = np.array([[*row, 0.0] for row in self._obstacle_list], dtype=float).reshape(-1, 4)
        """The NLP's obstacle parameters, one row per obstacle: north, east, radius and its switch (set each step)."""
        problem = (problems or ProblemCache()).problem(settings, self._n_obs, self._u_mid, self._u_half,
                                                       self._step_max)
        if tuple(problem.solver.name_in()) != _SOLVER_IN or tuple(problem.solver.name_out()) != _SOLVER_OUT:
            raise RuntimeError(f"unexpected nlpsol signature {problem.solver.name_in()} -> {problem.solver.name_out()}")
        self._p = np.zeros(problem.n_param)
        """The parameters, bound to the three Functions' p (``_parameters`` fills every block each step)."""
        self._z_bounds = (np.full(2 * n, -1.0), np.full(2 * n, 1.0))
        with without_qpoases_banner():  # the bound call's own solver memory makes a qpOASES object, which prints
            self._solver = BoundFunction(problem.solver, clock, {1: self._p, 2: self._z_bounds[0],
                                                                 3: self._z_bounds[1], 4: problem.lbg, 5: problem.ubg})
        self._rollout = BoundFunction(problem.rollout, inputs={1: self._p})
        self._guess = BoundFunction(problem.guess, inputs={1: self._p})
        self.library = problem.library
        self._success_status = problem.success_status
        self._slices = {name: slice(a, b) for name, (a, b) in problem.param_offsets.items()}
        self._lbg = problem.lbg
        self._ubg = problem.ubg
        self._plan_z: np.ndarray | None = None
        self._lam_x: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self.last_command: np.ndarray | None = None
        self.solves = 0
        self.failures = 0
        self._failures_in_row = 0
        self._avoidance = NeighbourAvoidance(settings, mission.vehicle_id)
        self._model_error = (ModelErrorEstimator(settings.model_error, settings.alpha_v_s, settings.sample_time_s)
                             if settings.model_error.enabled else None)
        self._last_seen: tuple[float, np.ndarray] | None = None  # (t, state) of the step before
        self._nominal_model = ModelCorrection.nominal(settings.alpha_v_s).as_parameters()
        self._wind = np.zeros(2)
        self._slot_track = SlotTrackMemo(mission, settings.sample_time_s, n)
        self._last_message: tuple[NmpcStep, float, NeighbourPrediction] | None = None
        """(step, its time, the message made of it): ``prediction_message`` makes it once."""

    @property
    def encounter_rules(self) -> EncounterRules:
        """When a pair is in conflict (safe mode's hysteresis); its ``reach_m`` bounds who can come close."""
        return self._avoidance.rules

    # ------------------------------------------------------------------ helpers
    def _scale(self, u: np.ndarray) -> np.ndarray:
        return (np.asarray(u, dtype=float) - self._u_mid) / self._u_half

    def _unscale(self, z: np.ndarray) -> np.ndarray:
        return self._u_mid + self._u_half * z

    def initial_command(self, state: StateLike) -> np.ndarray:
        """The command taken as in force before the first step: the state's speed and roll, clipped."""
        state = state_vector(state)
        return self.settings.limits.clip(state[3], state[4])

    def _project(self, command: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """Remove round-off outside Table 1 (the solver meets the constraints to ~1e-9).

        numpy's ``clip(command, maximum(low, u_prev - step), minimum(high, u_prev + step))``, element by element in
        floats (numpy's calls on two numbers cost more than the rest of this): the same bits for finite values that
        are not signed zeros tied with a bound. The plan is finite (a failed solve's is replaced) and the bounds are
        not zero, so that is every case here; numpy would differ for a NaN (kept, not clipped) and in which zero a
        tie of 0.0 and -0.0 gives.
        """
        out = []
        for x, prev, low, high, step in zip(command.tolist(), u_prev.tolist(), *self._u_bounds):
            below, above = prev - step, prev + step
            lo = low if low >= below else below  # np.maximum(low, below)
            hi = high if high <= above else above  # np.minimum(high, above)
            x = x if x > lo else lo  # np.clip: min(max(x, lo), hi)
            out.append(x if x < hi else hi)
        return np.array(out)

    def _obstacle_switches(self, state: np.ndarray) -> list[float]:
        """Which obstacles are switched on at time k (outside the optimisation, as in (3.3)).

        Paper mode: l^s(k) < l_D and l^sp(k) < l_M. Smooth mode: l^s(k) < l_D, or the
        course's closest approach is less than ``obstacle_lookahead_s`` ahead and closer
        than l_M plus the margin (the penalty then decides how much to turn).
        """
        safe = self.settings.safety
        switches = []
        north, east, psi, speed = state[:4].tolist()
        c, s_ = math.cos(psi), math.sin(psi)
        ground_speed = speed
        wind_n, wind_e = self._wind.tolist()
        if wind_n or wind_e:  # the course line is the ground track
            g_n, g_e = speed * c + wind_n, speed * s_ + wind_e
            ground_speed = math.hypot(g_n, g_e)
            c, s_ = g_n / ground_speed, g_e / ground_speed
        for on, oe, rad in self._obstacle_list:
            l_s = math.hypot(north - on, east - oe) - rad
            along, l_sp = course_closest_approach(north, east, c, s_, on, oe, rad, sqrt=math.sqrt)
            if self.settings.penalty == "paper":
                on_now = l_s < safe.obstacle_check_distance_m and along > 0 and l_sp < safe.obstacle_clearance_m
            else:
                reach = ground_speed * safe.obstacle_lookahead_s
                conflict = 0 < along < reach and l_sp < safe.obstacle_clearance_m + safe.obstacle_lookahead_margin_m
                on_now = l_s < safe.obstacle_check_distance_m or conflict
            switches.append(float(on_now))
        return switches

    # ------------------------------------------------------------------ the step
    def step(self, t_s: float, state: StateLike, neighbours: Sequence[NeighbourPrediction] = (),
             wind_ne: Sequence[float] | None = None) -> NmpcStep:
        """Solve (3.9)-(3.10) at time ``t_s`` from ``state`` and return the command to apply.

        ``state`` is a :class:`~controller.state.VehicleState` or the model's 5-vector
        ``[north_m, east_m, psi_rad, v_m_s, roll_rad]`` (psi and v air-relative: in still air,
        course and speed over ground); ``neighbours`` are the predictions heard from the other
        vehicles (the newest of each is avoided; in safe mode the older ones within the timeout
        let the priority look up the common stamp); ``wind_ne`` is the (north, east) wind the
        model flies in (still air if None), as the autopilot or the agent estimates it.
        """
        state = self._checked_state(state)
        self._wind = self._checked_wind(wind_ne)
        u_prev = self.last_command if self.last_command is not None else self.initial_command(state)
        correction = self._learn_model_error(t_s, state)
        track, desired_now, error_now = self._sample_reference(t_s, state)
        z_guess = self._warm_start(u_prev)
        p, avoiding_obstacle, guess_states = self._parameters(state, u_prev, track, z_guess)
        own_key = priority_key(self.mission.vehicle_id, error_now, avoiding_obstacle)
        yielding = self._align_neighbours(t_s, state, guess_states, p, own_key, neighbours)
        outcome, status, stats = self._solve(z_guess, p, u_prev)
        ok = outcome != "failed"
        command, plan, reinitialised = self._accept_or_fall_back(ok, z_guess, u_prev, track)
        predicted = self._rollout(self._plan_z, p)[0].reshape(self._n + 1, 5).copy()  # X (5, N + 1) column-major: X.T
        result = NmpcStep(
            command=command,
            predicted_states=predicted,
            planned_commands=plan,
            ok=ok,
            status=status,
            outcome=outcome,
            failures_in_row=self._failures_in_row,
            reinitialised=reinitialised,
            solve_time_s=self._solver.wall_s,
            iterations=int(stats.get("iter_count", -1)),
            desired_ne=desired_now.copy(),
            distance_error_m=error_now,
            priority=own_key,
            avoiding_obstacle=avoiding_obstacle,
            avoiding_collision=bool(yielding),
            yielding_to=tuple(yielding),
            model_correction=correction,
        )
        self._avoidance.remember(self.prediction_message(t_s, result))
        self._last_seen = (t_s, state)
        return result

    def _learn_model_error(self, t_s: float, state: np.ndarray) -> ModelCorrection | None:
        """Take in the step flown since the one before (``controller.model_error``); the correction to fly now."""
        if self._model_error is None:
            return None
        if self._last_seen is not None and self.last_command is not None:
            t_before, before = self._last_seen
            if abs(t_s - t_before - self.settings.sample_time_s) < 1e-6:
                self._model_error.update(before, self.last_command, state)
        return self._model_error.correction

    @staticmethod
    def _checked_wind(wind_ne: Sequence[float] | None) -> np.ndarray:
        """``wind_ne`` as a float64 2-vector (zero if None); ValueError if it is not 2 finite numbers."""
        if wind_ne is None:
            return np.zeros(2)
        w = np.asarray(wind_ne, dtype=float)
        if w.shape != (2,) or not all(map(math.isfinite, w.tolist())):
            raise ValueError(f"wind must be 2 finite numbers [north_m_s, east_m_s], got {w}")
        return w

    def _checked_state(self, state: StateLike) -> np.ndarray:
        """``state`` as the model's float64 5-vector; ValueError if it is not 5 finite numbers."""
        x = state_vector(state)
        if x.shape != (5,) or not all(map(math.isfinite, x.tolist())):
            raise ValueError(f"state must be 5 finite numbers [north, east, psi, v, roll], got {x}")
        return x

    def _sample_reference(self, t_s: float, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """The slot's track over the horizon, its position now, and the distance to it now."""
        track = air_relative_track(self._slot_track.track(t_s), self._wind)
        if self._model_error is not None:  # the roll that turns the slot's rate at the estimated efficiency
            track = track.copy()
            track[:, 5] = np.arctan(np.tan(track[:, 5]) / self._model_error.correction.turn_efficiency)
        desired_now = track[0, :2]
        (north, east), (slot_north, slot_east) = state[:2].tolist(), desired_now.tolist()
        error_now = float(np.hypot(north - slot_north, east - slot_east))  # numpy's hypot, on floats: the same bits
        return track, desired_now, error_now

    def _warm_start(self, u_prev: np.ndarray) -> np.ndarray:
        """The initial guess: the previous plan shifted by one sample, or the held command."""
        if self._plan_z is None:
            return np.tile(self._scale(u_prev), self._n)
        return np.concatenate([self._plan_z[2:], self._plan_z[-2:]])

    def _parameters(self, state: np.ndarray, u_prev: np.ndarray, track: np.ndarray,
                    z_guess: np.ndarray) -> tuple[np.ndarray, bool, np.ndarray]:
        """p without the neighbour block, whether an obstacle is being avoided, and the warm start's states (5, N + 1)."""
        p = self._p  # every block is written below and in ``_align_neighbours``
        put = self._slices
        p[put["x0"]] = state
        p[put["wind"]] = self._wind
        p[put["model"]] = (self._model_error.correction.as_parameters() if self._model_error is not None
                           else self._nominal_model)
        p[put["u_prev"]] = u_prev
        p[put["track"]] = track.ravel()  # (N + 1, 6) row by row: the NLP's (6, N + 1) column-major
        switches = self._obstacle_switches(state)
        if self._n_obs:
            self._obstacle_block[:, 3] = switches
            p[put["obstacles"]] = self._obstacle_block.ravel()  # (4, n_obs) column-major: its rows in a row
        guess_states, raw = self._guess(z_guess, p)
        if self.settings.penalty != "paper" and self._n_obs:
            avoiding_obstacle = any(on > 0 and r > 1e-9 for on, r in zip(switches, raw.tolist()))
        else:
            avoiding_obstacle = any(on > 0 for on in switches)
        return p, avoiding_obstacle, guess_states.reshape(self._n + 1, 5).T  # a view: read before the next step

    def _align_neighbours(self, t_s: float, state: np.ndarray, guess_states: np.ndarray, p: np.ndarray,
                          own_key: PriorityKey, neighbours: Sequence[NeighbourPrediction]) -> list[int]:
        """Fill p's neighbour block from the aligned predictions (``guess_states``: the warm start's); the ids yielded to."""
        yielding, nb_block = self._avoidance.block(t_s, state, guess_states, own_key, neighbours, self._wind)
        if self._n_nb:
            p[self._slices["neighbours"]] = nb_block.ravel(order="F")
        return yielding

    def _solve(self, z_guess: np.ndarray, p: np.ndarray, u_prev: np.ndarray) -> tuple[str, str, dict]:
        """Run the solver from ``z_guess`` (and the previous multipliers); (outcome, status, stats)."""
        warm = self._lam_x is not None and self._plan_z is not None
        args = (z_guess, p, *self._z_bounds, self._lbg, self._ubg, self._lam_x if warm else 0.0,
                self._lam_g if warm else 0.0)
        if self._success_status is None:
            z_opt, f, _, lam_x, lam_g, _ = self._solver(*args)
            stats = self._solver.stats()
        else:  # the solver raises unless it succeeded (``controller.solvers.QUIET_SUCCESS``)
            try:
                z_opt, f, _, lam_x, lam_g, _ = self._solver(*args)
                stats = {"success": True, "return_status": self._success_status}
            except RuntimeError as error:
                if NOT_SUCCEEDED not in str(error):  # not the failure it was told to raise: a real error
                    raise
                z_opt, f, _, lam_x, lam_g, _ = self._solver.outputs
                stats = self._solver.stats()
        self.solves += 1
        status = str(stats.get("return_status", "unknown"))
        usable = all(map(math.isfinite, z_opt.tolist())) and math.isfinite(float(f[0]))
        if usable and bool(stats.get("success", False)):
            outcome = "solved"
        elif usable and status in ITERATE_STATUSES and self._feasible(z_opt, u_prev):
            outcome = "iterate"
        else:
            return "failed", status, stats
        self._plan_z = z_opt.copy()
        self._lam_x = lam_x.copy()
        self._lam_g = lam_g.copy()
        return outcome, status, stats

    def _feasible(self, z: np.ndarray, u_prev: np.ndarray, tol: float = 1e-6) -> bool:
        """Whether the scaled plan ``z`` keeps Table 1's bounds and rate limits (to ``tol``, scaled)."""
        zz = z.reshape(self._n, 2)
        steps = np.diff(np.vstack([self._scale(u_prev), zz]), axis=0).ravel()
        return bool(np.all(np.abs(z) <= 1 + tol) and np.all(steps >= self._lbg - tol) and np.all(steps <= self._ubg + tol))

    def _accept_or_fall_back(self, ok: bool, z_guess: np.ndarray, u_prev: np.ndarray,
                             track: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """The command and plan to apply (the solution, or a fallback plan), and whether it was a re-initialisation."""
        reinitialised = False
        if ok:
            self._failures_in_row = 0
        else:
            self.failures += 1
            self._failures_in_row += 1
            reinitialised = self._failures_in_row >= self.settings.reinit_after_failures
            self._plan_z = self._ramp_to_reference(u_prev, track) if reinitialised else z_guess
            self._lam_x = self._lam_g = None
        plan = self._unscale(self._plan_z.reshape(self._n, 2))
        command = self._project(plan[0], u_prev)
        plan[0] = command
        self._plan_z = self._scale(plan).ravel()
        self.last_command = command
        return command, plan, reinitialised

    def _ramp_to_reference(self, u_prev: np.ndarray, track: np.ndarray) -> np.ndarray:
        """A fresh scaled plan: from ``u_prev`` towards the slot's own [v_d, roll_d], within bounds and rate limits."""
        lo, hi = self._u_mid - self._u_half, self._u_mid + self._u_half
        plan, u = [], u_prev
        for k in range(self._n):
            wanted = np.clip(track[k, 4:6], lo, hi)
            u = u + np.clip(wanted - u, -self._step_max, self._step_max)
            plan.append(self._scale(u))
        return np.concatenate(plan)

    def prediction_message(self, t_s: float, result: NmpcStep) -> NeighbourPrediction:
        """What this UAV tells its neighbours after the step at ``t_s`` (``result``: that step's).

        The message of the last step is the one the step kept for the priority (``NeighbourAvoidance.remember``),
        not a second one: it is immutable.
        """
        last = self._last_message
        if last is not None and last[0] is result and last[1] == t_s:
            return last[2]
        message = NeighbourPrediction(
            vehicle_id=self.mission.vehicle_id,
            stamp_s=t_s,
            sample_time_s=self.settings.sample_time_s,
            positions_ne=result.predicted_states[:, :2],
            distance_error_m=result.distance_error_m,
            avoiding_obstacle=result.avoiding_obstacle,
        )
        self._last_message = (result, t_s, message)
        return message
