"""One vehicle's NMPC, eqs. (3.1), (3.2), (3.9), (3.10), with the penalties (3.3) and (3.6).

The NLP is built once per vehicle (single shooting over the N commands, scaled to [-1, 1])
and warm-started from the shifted previous solution. What changes from step to step (the
state, the last applied command, the slot's track, the obstacle and neighbour switches,
the neighbours' aligned predictions) enters as the parameter vector.

A failed solve is never hidden: it is reported (``ok`` False, the solver's status) and the
command falls back to the shifted previous plan, which satisfies the bounds and the rate
limits by construction because it was feasible when it was made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

from controller.model import discrete_model_function
from controller.neighbours import NeighbourPrediction, aligned_positions
from controller.penalties import ahead_weight, clearance, course_closest_approach, within_reach
from controller.priority import PriorityKey, has_priority_over, priority_key
from controller.settings import NmpcSettings
from controller.solvers import make_solver
from mission.geometry import SlotOffset, slot_position
from mission.obstacles import Obstacle
from mission.physics import GRAVITY_M_S2
from mission.reference import ReferenceTrajectory

__all__ = ["VehicleMission", "NmpcStep", "FormationNmpc"]

_TRACK_COLUMNS = 6  # north, east, cos psi_d, sin psi_d, v_d, roll_d
_OBSTACLE_COLUMNS = 4  # north, east, radius, switch
_HESSIAN_RIDGE = 1e-3  # Levenberg-Marquardt term: keeps the QP strictly convex


@dataclass(frozen=True)
class VehicleMission:
    """What one aircraft knows of the mission: its id, its slot, the reference, the obstacles."""

    vehicle_id: int
    slot: SlotOffset
    reference: ReferenceTrajectory
    obstacles: tuple[Obstacle, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.vehicle_id, int) or self.vehicle_id < 0:
            raise ValueError(f"vehicle_id must be an integer >= 0, got {self.vehicle_id!r}")

    def slot_track(self, times_s: np.ndarray) -> np.ndarray:
        """Rows [north, east, cos psi_d, sin psi_d, v_d, roll_d] of the slot at ``times_s``.

        The slot is a point of the rigid frame that moves with the reference; in a turn of
        rate w its velocity is (v_r - w r) forward + (w f) right (offset f forward, r right),
        and its coordinated-turn roll is atan(v_slot w / g).
        """
        rows = self.reference.sample(times_s)
        psi, v_r, w = rows[:, 2], rows[:, 3], rows[:, 4]
        c, s = np.cos(psi), np.sin(psi)
        f, r = self.slot.forward_m, self.slot.right_m
        north, east = slot_position(rows[:, 0], rows[:, 1], c, s, self.slot)
        v_fwd = v_r - w * r
        v_right = w * f
        speed = np.hypot(v_fwd, v_right)
        course = psi + np.arctan2(v_right, v_fwd)
        roll = np.arctan(speed * w / GRAVITY_M_S2)
        return np.column_stack([north, east, np.cos(course), np.sin(course), speed, roll])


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
    status: str
    solve_time_s: float
    iterations: int
    desired_ne: np.ndarray
    distance_error_m: float
    priority: PriorityKey
    avoiding_obstacle: bool
    avoiding_collision: bool
    yielding_to: tuple[int, ...]


class FormationNmpc:
    """The distributed NMPC of one vehicle: build once, then ``step`` every Ts."""

    def __init__(self, settings: NmpcSettings, mission: VehicleMission) -> None:
        self.settings = settings
        self.mission = mission
        n = settings.horizon_steps
        self._n = n
        lim = settings.limits
        self._u_mid = np.array([(lim.speed_min_m_s + lim.speed_max_m_s) / 2, 0.0])
        self._u_half = np.array([(lim.speed_max_m_s - lim.speed_min_m_s) / 2, lim.roll_max_rad])
        self._step_max = np.array([settings.speed_step_max_m_s, settings.roll_step_max_rad])
        self._n_obs = len(mission.obstacles)
        self._n_nb = settings.max_neighbours
        self._obstacle_rows = np.array(
            [[o.north_m, o.east_m, o.radius_m] for o in mission.obstacles], dtype=float
        ).reshape(-1, 3)
        self._build()
        self._plan_z: np.ndarray | None = None
        self._lam_x: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self.last_command: np.ndarray | None = None
        self.solves = 0
        self.failures = 0

    # ------------------------------------------------------------------ building
    def _param_sizes(self) -> list[tuple[str, int]]:
        n = self._n
        return [
            ("x0", 5),
            ("u_prev", 2),
            ("track", _TRACK_COLUMNS * (n + 1)),
            ("obstacles", _OBSTACLE_COLUMNS * self._n_obs),
            ("neighbours", (2 * n + 1) * self._n_nb),
        ]

    def _build(self) -> None:
        s = self.settings
        n = self._n
        L = s.length_scale_m
        V = s.speed_scale_m_s
        w = s.weights
        safe = s.safety
        step_fn = discrete_model_function(s.alpha_v_s, s.alpha_roll_s, s.sample_time_s, s.model_substeps)

        z = ca.SX.sym("z", 2, n)
        sizes = self._param_sizes()
        p = ca.SX.sym("p", sum(k for _, k in sizes))
        self._param_offsets, offset = {}, 0
        for name, size in sizes:
            self._param_offsets[name] = (offset, offset + size)
            offset += size
        self._n_param = offset
        parts = {name: p[a:b] for name, (a, b) in self._param_offsets.items()}

        u_mid = ca.DM(self._u_mid)
        u_half = ca.DM(self._u_half)
        u = ca.repmat(u_mid, 1, n) + ca.repmat(u_half, 1, n) * z
        x0 = parts["x0"]
        track = ca.reshape(parts["track"], _TRACK_COLUMNS, n + 1)
        xs = [x0]
        for k in range(n):
            xs.append(step_fn(xs[-1], u[:, k]))
        X = ca.horzcat(*xs)

        # The cost is a sum of squared residuals (tracking, smooth penalties) plus, in
        # "paper" mode, the linear penalty terms. The solver gets the Gauss-Newton Hessian
        # 2 J^T J of the squares: positive semi-definite by construction, so the SQP needs
        # no convexification (the linear terms have no curvature).
        residuals = []
        linear = []

        def add(weight, *terms):
            root = math.sqrt(weight)
            residuals.extend(root * t for t in terms)

        def track_terms(k, position_weight):
            add(position_weight, (X[0, k] - track[0, k]) / L, (X[1, k] - track[1, k]) / L)
            # wrap-free heading error: |t(psi) - t(psi_d)|^2 = 2 (1 - cos(psi - psi_d))
            add(w.heading / 2, ca.cos(X[2, k]) - track[2, k], ca.sin(X[2, k]) - track[3, k])
            add(w.speed, (X[3, k] - track[4, k]) / V)

        for k in range(1, n):
            track_terms(k, w.position)
        for k in range(n):
            add(w.speed_command, (u[0, k] - track[4, k]) / V)
            add(w.roll_command, u[1, k] - track[5, k])
        # Q_N: the terminal error, and a cost-to-go: the error lookahead_s later if the UAV
        # and its slot both kept their terminal velocities, e + tau (v_uav - v_slot).
        # It vanishes in a matched steady turn, so it does not make the UAV cut corners.
        track_terms(n, w.terminal_position)
        tau = w.lookahead_s
        rel_vn = X[3, n] * ca.cos(X[2, n]) - track[4, n] * track[2, n]
        rel_ve = X[3, n] * ca.sin(X[2, n]) - track[4, n] * track[3, n]
        add(
            w.lookahead_position,
            (X[0, n] - track[0, n] + tau * rel_vn) / L,
            (X[1, n] - track[1, n] + tau * rel_ve) / L,
        )

        obstacle_raw = []
        obs = ca.reshape(parts["obstacles"], _OBSTACLE_COLUMNS, self._n_obs) if self._n_obs else None
        l_m = safe.obstacle_clearance_m
        a_w = safe.obstacle_weight
        for j in range(self._n_obs):
            on, oe, rad, switch = obs[0, j], obs[1, j], obs[2, j], obs[3, j]
            raw = 0
            for k in range(1, n + 1):
                l_s = clearance(X[0, k], X[1, k], on, oe, rad)
                if s.penalty == "paper":
                    term = -a_w * (l_s - l_m) / L
                    linear.append(switch * term)
                    raw += term
                    continue
                near = ca.fmax((l_m - l_s) / l_m, 0)
                along, l_sp = course_closest_approach(X[0, k], X[1, k], ca.cos(X[2, k]), ca.sin(X[2, k]), on, oe, rad)
                reach = within_reach(along, X[3, k] * safe.obstacle_lookahead_s)
                wanted = l_m + safe.obstacle_lookahead_margin_m
                course = ahead_weight(along) * reach * ca.fmax((wanted - l_sp) / wanted, 0)
                add(a_w, switch * near)
                add(a_w / n, switch * course)
                raw += a_w * near**2 + a_w / n * course**2
            obstacle_raw.append(raw)

        nb = ca.reshape(parts["neighbours"], 2 * n + 1, self._n_nb) if self._n_nb else None
        two_d_d = 2 * safe.protected_radius_m
        d_d = safe.protected_radius_m
        b_w = safe.collision_weight
        for j in range(self._n_nb):
            switch = nb[2 * n, j]
            for k in range(1, n + 1):
                d = ca.sqrt((X[0, k] - nb[2 * (k - 1), j]) ** 2 + (X[1, k] - nb[2 * (k - 1) + 1, j]) ** 2 + 1.0)
                if s.penalty == "paper":
                    linear.append(switch * -b_w * (d - two_d_d) / L)
                else:
                    # smooth: free in the outer protected zone, steep once the other UAV
                    # is inside this one's own protected circle (d < d_D)
                    add(b_w, switch * ca.fmax((d_d - d) / d_d, 0))

        r = ca.vertcat(*residuals)
        cost = ca.sumsqr(r) + (sum(linear) if linear else 0)
        u_prev_scaled = (parts["u_prev"] - u_mid) / u_half
        g = ca.vec(ca.horzcat(z[:, 0] - u_prev_scaled, z[:, 1:] - z[:, :-1]))
        zv = ca.vec(z)
        jac_r = ca.jacobian(r, zv)
        lam_f = ca.SX.sym("lam_f")
        lam_g = ca.SX.sym("lam_g", g.shape[0])
        gauss_newton = ca.Function(
            "nlp_hess_l",
            [zv, p, lam_f, lam_g],
            [ca.densify(2 * lam_f * (ca.mtimes(jac_r.T, jac_r) + _HESSIAN_RIDGE * ca.DM.eye(2 * n)))],
            ["x", "p", "lam_f", "lam_g"],
            ["hess_gamma_x_x"],
        )
        self._solver = make_solver(s.solver, {"x": zv, "p": p, "f": cost, "g": g}, gauss_newton)
        step_scaled = self._step_max / self._u_half
        self._lbg = -np.tile(step_scaled, n)
        self._ubg = np.tile(step_scaled, n)
        self._rollout = ca.Function("rollout", [ca.vec(z), p], [X])
        # Penalty values per obstacle (un-switched) at a plan: what "avoiding" means in smooth mode.
        self._obstacle_penalties = ca.Function(
            "obstacle_penalties", [ca.vec(z), p], [ca.vertcat(*obstacle_raw) if obstacle_raw else ca.DM.zeros(0)]
        )

    # ------------------------------------------------------------------ helpers
    def _scale(self, u: np.ndarray) -> np.ndarray:
        return (np.asarray(u, dtype=float) - self._u_mid) / self._u_half

    def _unscale(self, z: np.ndarray) -> np.ndarray:
        return self._u_mid + self._u_half * z

    def _put(self, p: np.ndarray, name: str, values) -> None:
        a, b = self._param_offsets[name]
        p[a:b] = np.asarray(values, dtype=float).ravel(order="F") if np.ndim(values) > 1 else values

    def initial_command(self, state: np.ndarray) -> np.ndarray:
        """The command taken as in force before the first step: the state's speed and roll, clipped."""
        lim = self.settings.limits
        return np.array(
            [np.clip(state[3], lim.speed_min_m_s, lim.speed_max_m_s), np.clip(state[4], -lim.roll_max_rad, lim.roll_max_rad)]
        )

    def _project(self, command: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """Remove round-off outside Table 1 (the solver meets the constraints to ~1e-9)."""
        lo = np.maximum(self._u_mid - self._u_half, u_prev - self._step_max)
        hi = np.minimum(self._u_mid + self._u_half, u_prev + self._step_max)
        return np.clip(command, lo, hi)

    def _obstacle_switches(self, state: np.ndarray) -> np.ndarray:
        """Which obstacles are switched on at time k (outside the optimisation, as in (3.3)).

        Paper mode: l^s(k) < l_D and l^sp(k) < l_M. Smooth mode: l^s(k) < l_D, or the
        course's closest approach is less than ``obstacle_lookahead_s`` ahead and closer
        than l_M plus the margin (the penalty then decides how much to turn).
        """
        safe = self.settings.safety
        switches = np.zeros(self._n_obs)
        c, s_ = math.cos(state[2]), math.sin(state[2])
        for j, (on, oe, rad) in enumerate(self._obstacle_rows):
            l_s = math.hypot(state[0] - on, state[1] - oe) - rad
            along, l_sp = course_closest_approach(state[0], state[1], c, s_, on, oe, rad, sqrt=math.sqrt)
            if self.settings.penalty == "paper":
                on_now = l_s < safe.obstacle_check_distance_m and along > 0 and l_sp < safe.obstacle_clearance_m
            else:
                reach = state[3] * safe.obstacle_lookahead_s
                conflict = 0 < along < reach and l_sp < safe.obstacle_clearance_m + safe.obstacle_lookahead_margin_m
                on_now = l_s < safe.obstacle_check_distance_m or conflict
            switches[j] = float(on_now)
        return switches

    # ------------------------------------------------------------------ the step
    def step(self, t_s: float, state: Sequence[float], neighbours: Sequence[NeighbourPrediction] = ()) -> NmpcStep:
        """Solve (3.9)-(3.10) at time ``t_s`` from ``state`` and return the command to apply."""
        s = self.settings
        n = self._n
        state = np.asarray(state, dtype=float)
        if state.shape != (5,) or not np.all(np.isfinite(state)):
            raise ValueError(f"state must be 5 finite numbers [north, east, psi, v, roll], got {state}")
        u_prev = self.last_command if self.last_command is not None else self.initial_command(state)

        times = t_s + s.sample_time_s * np.arange(n + 1)
        track = self.mission.slot_track(times)
        desired_now = track[0, :2]
        error_now = float(np.hypot(state[0] - desired_now[0], state[1] - desired_now[1]))

        if self._plan_z is None:
            z_guess = np.tile(self._scale(u_prev), n)
        else:
            z_guess = np.concatenate([self._plan_z[2:], self._plan_z[-2:]])

        p = np.zeros(self._n_param)
        self._put(p, "x0", state)
        self._put(p, "u_prev", u_prev)
        self._put(p, "track", track.T)
        switches = self._obstacle_switches(state)
        if self._n_obs:
            self._put(p, "obstacles", np.column_stack([self._obstacle_rows, switches]).T)
        if self.settings.penalty == "smooth" and self._n_obs:
            raw = np.asarray(self._obstacle_penalties(z_guess, p)).ravel()
            avoiding_obstacle = bool(np.any((switches > 0) & (raw > 1e-9)))
        else:
            avoiding_obstacle = bool(np.any(switches > 0))
        own_key = priority_key(self.mission.vehicle_id, error_now, avoiding_obstacle)

        guess_states = np.asarray(self._rollout(z_guess, p))
        yielding, nb_block = self._neighbour_block(t_s, state, guess_states, own_key, neighbours)
        if self._n_nb:
            self._put(p, "neighbours", nb_block)

        args = dict(x0=z_guess, p=p, lbx=-1.0, ubx=1.0, lbg=self._lbg, ubg=self._ubg)
        if self._lam_x is not None and self._plan_z is not None:
            args.update(lam_x0=self._lam_x, lam_g0=self._lam_g)
        result = self._solver(**args)
        stats = self._solver.stats()
        self.solves += 1
        ok = bool(stats.get("success", False))
        z_opt = np.asarray(result["x"]).ravel()
        if ok and not np.all(np.isfinite(z_opt)):
            ok = False
        status = str(stats.get("return_status", "unknown"))
        if ok:
            self._plan_z = z_opt
            self._lam_x = np.asarray(result["lam_x"]).ravel()
            self._lam_g = np.asarray(result["lam_g"]).ravel()
        else:
            self.failures += 1
            self._plan_z = z_guess  # the shifted previous plan (or the held command)
            self._lam_x = self._lam_g = None
        plan = self._unscale(self._plan_z.reshape(n, 2))
        command = self._project(plan[0], u_prev)
        plan[0] = command
        self._plan_z = self._scale(plan).ravel()
        self.last_command = command
        predicted = np.asarray(self._rollout(self._plan_z, p)).T
        return NmpcStep(
            command=command,
            predicted_states=predicted,
            planned_commands=plan,
            ok=ok,
            status=status,
            solve_time_s=float(stats.get("t_wall_total", float("nan"))),
            iterations=int(stats.get("iter_count", -1)),
            desired_ne=desired_now.copy(),
            distance_error_m=error_now,
            priority=own_key,
            avoiding_obstacle=avoiding_obstacle,
            avoiding_collision=bool(yielding),
            yielding_to=tuple(yielding),
        )

    def _neighbour_block(self, t_s, state, guess_states, own_key, neighbours):
        """Aligned positions and switches of the nearest neighbours this UAV must avoid."""
        n = self._n
        safe = self.settings.safety
        two_d_d = 2 * safe.protected_radius_m
        block = np.zeros((2 * n + 1, self._n_nb))
        candidates = []
        for pred in neighbours:
            if pred.vehicle_id == self.mission.vehicle_id:
                continue
            positions = aligned_positions(pred, t_s, n)
            d_now = float(np.hypot(*(state[:2] - positions[0])))
            theirs = priority_key(pred.vehicle_id, pred.distance_error_m, pred.avoiding_obstacle)
            if has_priority_over(own_key, theirs):
                continue
            if self.settings.penalty == "paper":
                on = d_now < two_d_d
            else:
                gaps = np.hypot(*(guess_states[:2, :] - positions.T))
                on = bool(d_now < two_d_d or gaps.min() < two_d_d)
            if on:
                candidates.append((d_now, pred.vehicle_id, positions))
        candidates.sort(key=lambda c: (c[0], c[1]))
        yielding = []
        for slot, (_, vid, positions) in enumerate(candidates[: self._n_nb]):
            block[: 2 * n, slot] = positions[1:].ravel()
            block[2 * n, slot] = 1.0
            yielding.append(vid)
        return yielding, block

    def prediction_message(self, t_s: float, result: NmpcStep) -> NeighbourPrediction:
        """What this UAV tells its neighbours after the step at ``t_s``."""
        return NeighbourPrediction(
            vehicle_id=self.mission.vehicle_id,
            stamp_s=t_s,
            sample_time_s=self.settings.sample_time_s,
            positions_ne=result.predicted_states[:, :2],
            distance_error_m=result.distance_error_m,
            avoiding_obstacle=result.avoiding_obstacle,
        )
