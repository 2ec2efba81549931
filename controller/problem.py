"""The NLP of one vehicle's NMPC, eqs. (3.1), (3.2), (3.9), (3.10), built once as casadi Functions.

Single shooting over the N commands, scaled to [-1, 1]. The cost is a sum of squared
residuals (tracking, smooth penalties) plus, in "paper" mode, the linear penalty terms of
(3.3) and (3.6). The SQP solvers get a Hessian built from the squares (the linear terms'
curvature, through the distances they are linear in, is left out):
- sqp-rti (one iteration a step) the Gauss-Newton 2 J^T J, positive semi-definite by construction;
- sqpmethod the exact Hessian of the tracking residuals' squares plus the Gauss-Newton one of
  the rest (the penalties, with their kinks, and the command steps), its eigenvalues clipped to
  make it positive definite (``controller.solvers.CONVEXIFY_OPTIONS``). Far from the slot the
  tracking residuals are large and Gauss-Newton misses their curvature: with it alone the SQP
  converged only linearly (arrow20 at 20 aircraft, 60 s: 9 iterations a solve on average, 30,
  the limit, in 9 % of them; now 2.6 and none). The exact Hessian of every term did better still
  there (1.2), but at the penalties' kinks its steps failed the line search (6 failed solves in
  the 100-seed sweep of paper_arrow, against none).
What changes from step to step enters as the parameter vector p, laid out by :func:`parameter_layout`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from controller.model import discrete_model_function
from controller.native import CCompiler, c_sources, fingerprint, problem_hint
from controller.penalties import ahead_weight, clearance, course_closest_approach, within_reach
from controller.settings import NmpcSettings
from controller.solvers import COMPILABLE, QUIET_SUCCESS, make_solver

__all__ = ["TRACK_COLUMNS", "OBSTACLE_COLUMNS", "NEIGHBOUR_EXTRA", "NmpcProblem", "ProblemCache", "parameter_layout",
           "build_problem"]

TRACK_COLUMNS = 6  # north, east, cos psi_d, sin psi_d, v_d, roll_d
OBSTACLE_COLUMNS = 4  # north, east, radius, switch
NEIGHBOUR_EXTRA = 4  # after the N positions: near switch, look-ahead switch, velocity north, east
_HESSIAN_RIDGE = 1e-3  # Levenberg-Marquardt term: keeps the QP strictly convex


@dataclass(frozen=True)
class NmpcProblem:
    """The built NLP and what a step needs to fill its parameters and read its solution."""

    solver: ca.Function = field(repr=False)
    """``nlpsol`` over the scaled commands z (2 N), parameters p."""
    rollout: ca.Function = field(repr=False)
    """``rollout(z, p) -> X``: the states (5, N + 1) under the plan z from p's x0."""
    guess: ca.Function = field(repr=False)
    """``guess(z, p) -> (X, obstacle_raw)``: the rollout and the smooth-mode penalty per obstacle (un-switched)
    of a plan, in one call (what a step evaluates of its warm start before the solve)."""
    param_offsets: dict[str, tuple[int, int]]
    """Slice [start, stop) of each named block of p."""
    n_param: int
    """Length of p."""
    lbg: np.ndarray = field(repr=False)
    """Lower bounds of the scaled rate constraints."""
    ubg: np.ndarray = field(repr=False)
    """Upper bounds of the scaled rate constraints."""
    library: str | None = None
    """The compiled library the Functions above come from (``controller.native``); None: interpreted."""
    success_status: str | None = None
    """Set when ``solver`` raises RuntimeError on every solve that does not succeed (``controller.solvers.QUIET_SUCCESS``):
    the status of one that returns. None: it returns from every solve, and its statistics tell."""


class ProblemCache:
    """The NLPs built so far, by settings and obstacle count: the controllers of one process that fly the same
    problem share its Functions (each calls them on its own memory), built once; ``compile_c`` as in
    :func:`build_problem`."""

    def __init__(self, compile_c: CCompiler | None = None) -> None:
        self.compile_c = compile_c
        self._built: dict[tuple[NmpcSettings, int], NmpcProblem] = {}

    def problem(self, settings: NmpcSettings, n_obstacles: int, u_mid: np.ndarray, u_half: np.ndarray,
                step_max: np.ndarray) -> NmpcProblem:
        """:func:`build_problem`'s NLP (``u_mid``, ``u_half``, ``step_max``: those ``settings`` give), built on first use."""
        key = (settings, n_obstacles)
        if key not in self._built:
            self._built[key] = build_problem(settings, n_obstacles, u_mid, u_half, step_max, self.compile_c)
        return self._built[key]


def parameter_layout(horizon_steps: int, n_obstacles: int, n_neighbours: int) -> list[tuple[str, int]]:
    """Named blocks of p, in order, with their sizes."""
    n = horizon_steps
    return [
        ("x0", 5),
        ("wind", 2),
        ("model", 3),
        ("u_prev", 2),
        ("track", TRACK_COLUMNS * (n + 1)),
        ("obstacles", OBSTACLE_COLUMNS * n_obstacles),
        ("neighbours", (2 * n + NEIGHBOUR_EXTRA) * n_neighbours),
    ]


class _CostTerms:
    """The cost as it is built: squared residuals (with their weights folded in) and linear terms."""

    def __init__(self) -> None:
        self.residuals: list = []
        self.linear: list = []

    def add(self, weight: float, *terms) -> None:
        """Add ``weight * term**2`` for each term, as the residual ``sqrt(weight) * term``."""
        if weight == 0:
            return
        root = math.sqrt(weight)
        self.residuals.extend(root * t for t in terms)


def build_problem(settings: NmpcSettings, n_obstacles: int, u_mid: np.ndarray, u_half: np.ndarray,
                  step_max: np.ndarray, compile_c: CCompiler | None = None) -> NmpcProblem:
    """Build the NLP for ``n_obstacles`` obstacles and ``settings.max_neighbours`` neighbours.

    ``u_mid`` and ``u_half`` scale the commands (u = u_mid + u_half z, |z| <= 1 is Table 1's
    bounds); ``step_max`` bounds |u(k) - u(k-1)| per sample. With ``compile_c`` (and
    ``settings.compiled``, and a solver that can load compiled code) the Functions come from the
    C library it returns (``controller.native``): the same numbers, faster.
    """
    s = settings
    n = s.horizon_steps
    raises = s.solver in QUIET_SUCCESS and not s.solver_stats
    sizes = parameter_layout(n, n_obstacles, s.max_neighbours)
    param_offsets, offset = {}, 0
    for name, size in sizes:
        param_offsets[name] = (offset, offset + size)
        offset += size
    step_scaled = step_max / u_half

    def problem(solver, rollout, guess, library) -> NmpcProblem:
        return NmpcProblem(solver=solver, rollout=rollout, guess=guess, param_offsets=param_offsets, n_param=offset,
                           lbg=-np.tile(step_scaled, n), ubg=np.tile(step_scaled, n), library=library,
                           success_status=QUIET_SUCCESS[s.solver] if raises else None)

    compiling = compile_c is not None and s.compiled and s.solver in COMPILABLE
    remembers = compiling and callable(getattr(compile_c, "recall", None)) and callable(getattr(compile_c, "note", None))
    hint = problem_hint(settings, n_obstacles, u_mid, u_half, step_max) if remembers else None
    library = compile_c.recall(_LIBRARY, hint) if remembers else None
    if library is not None:  # built by an earlier process: loaded without building the Functions again
        return problem(*_loaded(s.solver, library, raises), library)

    z = ca.SX.sym("z", 2, n)
    p = ca.SX.sym("p", offset)
    parts = {name: p[a:b] for name, (a, b) in param_offsets.items()}

    u_mid_dm = ca.DM(u_mid)
    u_half_dm = ca.DM(u_half)
    u = ca.repmat(u_mid_dm, 1, n) + ca.repmat(u_half_dm, 1, n) * z
    wind = parts["wind"]
    correction = parts["model"] if s.model_error.enabled else None
    X = _rollout_states(s, parts["x0"], u, wind, correction)

    cost = _CostTerms()
    _add_tracking(cost, s, X, u, ca.reshape(parts["track"], TRACK_COLUMNS, n + 1), correction)
    n_tracking = len(cost.residuals)
    obstacle_raw = _add_obstacles(cost, s, X, wind, parts["obstacles"], n_obstacles)
    _add_neighbours(cost, s, X, wind, parts["neighbours"])

    speed_steps = ca.horzcat(u[0, 0] - parts["u_prev"][0], u[0, 1:] - u[0, :-1])
    cost.add(s.weights.speed_command_change, *ca.horzsplit(speed_steps / s.speed_scale_m_s))
    r = ca.vertcat(*cost.residuals)
    f = ca.sumsqr(r) + (sum(cost.linear) if cost.linear else 0)
    u_prev_scaled = (parts["u_prev"] - u_mid_dm) / u_half_dm
    g = ca.vec(ca.horzcat(z[:, 0] - u_prev_scaled, z[:, 1:] - z[:, :-1]))
    zv = ca.vec(z)
    hessian = (_gauss_newton_hessian(r, zv, p, g, n) if s.solver == "sqp-rti"
               else _structured_hessian(r, n_tracking, zv, p, g, n) if s.solver == "sqpmethod" else None)
    solver = make_solver(s.solver, {"x": zv, "p": p, "f": f, "g": g}, hessian, raises)
    rollout = ca.Function("rollout", [zv, p], [ca.densify(X)])
    guess = ca.Function("guess", [zv, p], [ca.densify(X), ca.densify(ca.vertcat(*obstacle_raw)) if obstacle_raw
                                           else ca.DM.zeros(0)])
    if compiling:
        oracle = ca.Function("nlp", [zv, p], [f, g], ["x", "p"], ["f", "g"])
        # the SQP solvers' nlp_hess_l is ``hessian``; ipopt's its exact Hessian
        functions = [oracle, *(solver.get_function(name) for name in solver.get_function()), rollout, guess]
        key = fingerprint(functions)
        library = compile_c(_LIBRARY, key, lambda: c_sources(_LIBRARY, functions))
        if library is not None:
            if remembers:
                compile_c.note(_LIBRARY, hint, key)
            return problem(*_loaded(s.solver, library, raises), library)
    return problem(solver, rollout, guess, None)


_LIBRARY = "formation_nlp"
"""The compiled library's name (``controller.native``)."""


def _loaded(solver_name: str, library: str, raises: bool) -> tuple[ca.Function, ca.Function, ca.Function]:
    """(solver, rollout, guess) from the compiled ``library`` of the NLP's Functions."""
    solver = make_solver(solver_name, library, ca.external("nlp_hess_l", library), raises)
    return solver, ca.external("rollout", library), ca.external("guess", library)


def _rollout_states(s: NmpcSettings, x0, u, wind, correction=None):
    """X = [x0, x1, ..., xN] (5, N + 1): eq. (2.5) stepped under the commands u (2, N) in the wind (2,);
    with the model's ``correction`` [eta, alpha_v, offset] (``controller.model_error``) when given."""
    corrected = correction is not None
    step_fn = discrete_model_function(s.alpha_v_s, s.alpha_roll_s, s.sample_time_s, s.model_substeps, corrected)
    extra = (correction,) if corrected else ()
    xs = [x0]
    for k in range(s.horizon_steps):
        xs.append(step_fn(xs[-1], u[:, k], wind, *extra))
    return ca.horzcat(*xs)


def _add_tracking(cost: _CostTerms, s: NmpcSettings, X, u, track, correction=None) -> None:
    """Q and P of (3.2) over the horizon, then Q_N: the terminal error and a cost-to-go.

    With a model ``correction``, P's speed term compares the airspeed the command settles at
    (command plus the estimated offset) with the slot's; the roll term's roll_d is corrected by the caller.
    """
    n = s.horizon_steps
    L = s.length_scale_m
    V = s.speed_scale_m_s
    w = s.weights

    def track_terms(k, position_weight):
        cost.add(position_weight, (X[0, k] - track[0, k]) / L, (X[1, k] - track[1, k]) / L)
        # wrap-free heading error: |t(psi) - t(psi_d)|^2 = 2 (1 - cos(psi - psi_d))
        cost.add(w.heading / 2, ca.cos(X[2, k]) - track[2, k], ca.sin(X[2, k]) - track[3, k])
        cost.add(w.speed, (X[3, k] - track[4, k]) / V)

    for k in range(1, n):
        track_terms(k, w.position)
    settled = u[0, :] if correction is None else u[0, :] + correction[2]  # the airspeed each command settles at
    for k in range(n):
        cost.add(w.speed_command, (settled[k] - track[4, k]) / V)
        cost.add(w.roll_command, u[1, k] - track[5, k])
    # Q_N: the terminal error, and a cost-to-go: the error lookahead_s later if the UAV
    # and its slot both kept their terminal velocities, e + tau (v_uav - v_slot).
    # It vanishes in a matched steady turn, so it does not make the UAV cut corners.
    track_terms(n, w.terminal_position)
    tau = w.lookahead_s
    rel_vn = X[3, n] * ca.cos(X[2, n]) - track[4, n] * track[2, n]
    rel_ve = X[3, n] * ca.sin(X[2, n]) - track[4, n] * track[3, n]
    cost.add(
        w.lookahead_position,
        (X[0, n] - track[0, n] + tau * rel_vn) / L,
        (X[1, n] - track[1, n] + tau * rel_ve) / L,
    )


def _ground_velocity(X, k, wind):
    """(north, east) ground velocity of the predicted state k: air velocity plus wind."""
    return X[3, k] * ca.cos(X[2, k]) + wind[0], X[3, k] * ca.sin(X[2, k]) + wind[1]


def _course_line(X, k, wind):
    """(cos, sin, speed) of the ground track of the predicted state k; in still air exactly (cos psi, sin psi, v)."""
    g_n, g_e = _ground_velocity(X, k, wind)
    g_speed = ca.sqrt(g_n**2 + g_e**2 + 1e-6)
    calm = (wind[0] == 0) * (wind[1] == 0)
    return (ca.if_else(calm, ca.cos(X[2, k]), g_n / g_speed), ca.if_else(calm, ca.sin(X[2, k]), g_e / g_speed),
            ca.if_else(calm, X[3, k], g_speed))


def _add_obstacles(cost: _CostTerms, s: NmpcSettings, X, wind, obstacle_params, n_obstacles: int) -> list:
    """The obstacle penalty (3.3), switched per obstacle by p; returns each one's un-switched value.

    The course line is the ground track (air velocity plus wind), the reach the ground speed times the look-ahead.
    """
    n = s.horizon_steps
    L = s.length_scale_m
    safe = s.safety
    obstacle_raw = []
    obs = ca.reshape(obstacle_params, OBSTACLE_COLUMNS, n_obstacles) if n_obstacles else None
    l_m = safe.obstacle_clearance_m
    a_w = safe.obstacle_weight
    for j in range(n_obstacles):
        on, oe, rad, switch = obs[0, j], obs[1, j], obs[2, j], obs[3, j]
        raw = 0
        for k in range(1, n + 1):
            l_s = clearance(X[0, k], X[1, k], on, oe, rad)
            if s.penalty == "paper":
                term = -a_w * (l_s - l_m) / L
                cost.linear.append(switch * term)
                raw += term
                continue
            near = ca.fmax((l_m - l_s) / l_m, 0)
            c_k, s_k, g_speed = _course_line(X, k, wind)
            along, l_sp = course_closest_approach(X[0, k], X[1, k], c_k, s_k, on, oe, rad)
            reach = within_reach(along, g_speed * safe.obstacle_lookahead_s)
            wanted = l_m + safe.obstacle_lookahead_margin_m
            course = ahead_weight(along) * reach * ca.fmax((wanted - l_sp) / wanted, 0)
            cost.add(a_w, switch * near)
            cost.add(a_w / n, switch * course)
            raw += a_w * near**2 + a_w / n * course**2
        obstacle_raw.append(raw)
    return obstacle_raw


def _add_neighbours(cost: _CostTerms, s: NmpcSettings, X, wind, neighbour_params) -> None:
    """The collision penalty (3.6) against each neighbour slot, switched by p; in safe mode also the look-ahead.

    Look-ahead (safe mode): at each predicted step, the closest point of approach of the two
    UAVs if both kept their velocities (the neighbour's from its prediction), its time clipped
    to [0, collision_lookahead_s]; a miss closer than d_D is penalised, so that the yielding UAV
    turns away long before the protected zones meet (the horizon alone sees 2.5 s). d_D, not
    2 d_D: a UAV joining the paper's arrow passes 250 m from the slots beside its path. The
    miss is unsigned: the optimiser picks the side. A miss signed by a side chosen when the
    look-ahead switched on (by the give-way rule, pass behind) was tried and measured worse:
    37 of 100 paper_arrow seeds succeeded against 100 of 100, since a side fixed early can
    become unreachable when other neighbours press from that side.
    """
    n = s.horizon_steps
    safe = s.safety
    n_nb = s.max_neighbours
    nb = ca.reshape(neighbour_params, 2 * n + NEIGHBOUR_EXTRA, n_nb) if n_nb else None
    two_d_d = 2 * safe.protected_radius_m
    d_d = safe.protected_radius_m
    b_w = safe.collision_weight
    L = s.length_scale_m
    for j in range(n_nb):
        switch, cpa_switch, vel_n, vel_e = (nb[2 * n + c, j] for c in range(NEIGHBOUR_EXTRA))
        for k in range(1, n + 1):
            rel_n = nb[2 * (k - 1), j] - X[0, k]
            rel_e = nb[2 * (k - 1) + 1, j] - X[1, k]
            d = ca.sqrt(rel_n**2 + rel_e**2 + 1.0)
            if s.penalty == "paper":
                cost.linear.append(switch * -b_w * (d - two_d_d) / L)
                continue
            # smooth: free in the outer protected zone, steep once the other UAV
            # is inside this one's own protected circle (d < d_D)
            cost.add(b_w, switch * ca.fmax((d_d - d) / d_d, 0))
            if s.penalty == "safe":
                g_n, g_e = _ground_velocity(X, k, wind)
                w_n = vel_n - g_n
                w_e = vel_e - g_e
                t_cpa = ca.fmin(ca.fmax(-(rel_n * w_n + rel_e * w_e) / (w_n**2 + w_e**2 + 1e-6), 0),
                                safe.collision_lookahead_s)
                miss = ca.sqrt((rel_n + t_cpa * w_n) ** 2 + (rel_e + t_cpa * w_e) ** 2 + 1.0)
                cost.add(b_w / n, cpa_switch * ca.fmax((d_d - miss) / d_d, 0))


def _structured_hessian(r, n_tracking: int, zv, p, g, n: int) -> ca.Function:
    """``nlp_hess_l``: lam_f times the exact Hessian of the tracking residuals' squares (the first ``n_tracking`` of
    r: smooth, and large far from the slot) plus the Gauss-Newton 2 J^T J of the others (penalties with kinks,
    linear command steps) and the ridge; convexified by the solver (``controller.solvers.CONVEXIFY_OPTIONS``)."""
    tracking, rest = r[:n_tracking], r[n_tracking:]
    jac_rest = ca.jacobian(rest, zv)
    exact = ca.hessian(ca.sumsqr(tracking), zv)[0]
    return _hess_l(zv, p, g, lambda lam_f: lam_f * (exact + 2 * ca.mtimes(jac_rest.T, jac_rest)
                                                     + 2 * _HESSIAN_RIDGE * ca.DM.eye(2 * n)))


def _gauss_newton_hessian(r, zv, p, g, n: int) -> ca.Function:
    """``nlp_hess_l`` replaced by 2 lam_f (J^T J + ridge I), J the Jacobian of the residuals r."""
    jac_r = ca.jacobian(r, zv)
    return _hess_l(zv, p, g, lambda lam_f: 2 * lam_f * (ca.mtimes(jac_r.T, jac_r) + _HESSIAN_RIDGE * ca.DM.eye(2 * n)))


def _hess_l(zv, p, g, hessian_of) -> ca.Function:
    """casadi's ``nlp_hess_l`` signature around ``hessian_of(lam_f)`` (the Hessian, scaled by the cost's multiplier;
    the constraints are linear, so lam_g has no part in it)."""
    lam_f = ca.SX.sym("lam_f")
    lam_g = ca.SX.sym("lam_g", g.shape[0])
    return ca.Function("nlp_hess_l", [zv, p, lam_f, lam_g], [ca.densify(hessian_of(lam_f))],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
