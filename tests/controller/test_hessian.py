"""The SQP solvers' Hessians: sqpmethod's is the exact curvature of the tracking terms plus Gauss-Newton for the rest,
convexified; sqp-rti keeps Gauss-Newton (``controller.problem``, ``controller.solvers``)."""

import casadi as ca
import numpy as np
import pytest

from controller.problem import build_problem
from controller.settings import NmpcSettings
from controller.solvers import CONVEXIFY_OPTIONS, _options

RIDGE = 1e-3


def _problem(solver: str):
    settings = NmpcSettings(solver=solver, max_neighbours=2)
    lim = settings.limits
    u_mid = np.array([(lim.speed_min_m_s + lim.speed_max_m_s) / 2, 0.0])
    u_half = np.array([(lim.speed_max_m_s - lim.speed_min_m_s) / 2, lim.roll_max_rad])
    step_max = np.array([settings.speed_step_max_m_s, settings.roll_step_max_rad])
    return settings, build_problem(settings, 0, u_mid, u_half, step_max)


def _far_from_the_slot(problem, seed: int):
    """(z, p): a random plan, the UAV 2 km behind its slot and 40 deg off its course; every penalty switched off."""
    rng = np.random.default_rng(seed)
    p = np.zeros(problem.n_param)
    a, b = problem.param_offsets["x0"]
    p[a:b] = [-2000.0, 300.0, np.radians(40.0), 140.0, 0.1]
    a, b = problem.param_offsets["track"]
    n_points = (b - a) // 6
    track = np.zeros((6, n_points))
    track[0] = 75.0 * np.arange(n_points)  # the slot flies north at 150 m/s, Ts = 0.5 s
    track[2], track[4] = 1.0, 150.0
    p[a:b] = track.ravel(order="F")
    a, b = problem.param_offsets["u_prev"]
    p[a:b] = [140.0, 0.1]
    return rng.uniform(-0.9, 0.9, problem.solver.size1_in(0)), p


def _hessians(problem, z, p):
    """(the solver's nlp_hess_l, the exact Hessian of the whole cost from the solver's own oracle) at (z, p)."""
    zs, ps = ca.SX.sym("z", len(z)), ca.SX.sym("p", len(p))
    f = problem.solver.oracle()(zs, ps)[0]
    exact = ca.Function("exact", [zs, ps], [ca.hessian(f, zs)[0]])
    hess_l = problem.solver.get_function("nlp_hess_l")
    given = np.array(ca.densify(hess_l(z, p, 1.0, np.zeros(len(problem.lbg)))))
    return np.triu(given) + np.triu(given, 1).T, np.array(exact(z, p))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_sqpmethod_flies_the_exact_curvature_of_the_tracking_terms(seed):
    # with every penalty off, what is left besides tracking is linear (the command steps): the structured Hessian is
    # then the exact Hessian of the cost, plus the ridge
    _, problem = _problem("sqpmethod")
    z, p = _far_from_the_slot(problem, seed)
    given, exact = _hessians(problem, z, p)
    np.testing.assert_allclose(given, exact + 2 * RIDGE * np.eye(len(z)), rtol=1e-9, atol=1e-9)
    assert np.linalg.eigvalsh(exact).min() < 0  # indefinite far from the slot: the solver must convexify it


def test_sqp_rti_keeps_the_gauss_newton_hessian():
    # Gauss-Newton is positive semi-definite by construction and, far from the slot, not the exact curvature
    _, problem = _problem("sqp-rti")
    z, p = _far_from_the_slot(problem, 1)
    given, exact = _hessians(problem, z, p)
    assert np.linalg.eigvalsh(given).min() >= 2 * RIDGE * (1 - 1e-6)
    assert np.abs(given - 2 * RIDGE * np.eye(len(z)) - exact).max() > 1e-3 * np.abs(exact).max()


def test_only_sqpmethod_convexifies():
    assert CONVEXIFY_OPTIONS["convexify_strategy"] == "eigen-clip"
    assert _options("sqpmethod")[1].items() >= CONVEXIFY_OPTIONS.items()
    assert "convexify_strategy" not in _options("sqp-rti")[1]
