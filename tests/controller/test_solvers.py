"""Building a controller is silent on stdout (qpOASES' licence banner is dropped), and nothing else is lost."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controller.solvers import SOLVERS

ROOT = Path(__file__).resolve().parents[2]

BUILD = (
    "import math\n"
    "from controller import FormationNmpc, NmpcSettings, VehicleMission\n"
    "from mission.geometry import SlotOffset\n"
    "from mission.obstacles import Obstacle\n"
    "from mission.reference import ReferenceTrajectory\n"
    "ref = ReferenceTrajectory(0.0, 0.0, math.pi / 2, 150.0)\n"
    "mission = VehicleMission(0, SlotOffset(0.0, 0.0), ref, (Obstacle(3000.0, 50.0, 400.0),))\n"
    "print('before')\n"
    "nmpc = FormationNmpc(NmpcSettings(solver={solver!r}), mission)\n"
    "print('after')\n"
)


def _stdout(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout


@pytest.mark.parametrize("solver", SOLVERS)
def test_building_a_controller_prints_nothing_on_stdout(solver):
    # what is printed around the build still arrives, in order: stdout is restored after the build
    assert _stdout(BUILD.format(solver=solver)) == "before\nafter\n"


def test_stepping_after_a_silent_build_prints_nothing():
    code = BUILD.format(solver="sqpmethod") + "step = nmpc.step(0.0, [0.0, -500.0, math.pi / 2, 150.0, 0.0])\nassert step.ok\n"
    assert _stdout(code) == "before\nafter\n"


def test_other_text_printed_during_a_build_is_passed_on():
    code = (
        "from controller.solvers import without_qpoases_banner\n"
        "with without_qpoases_banner():\n"
        "    print('kept')\n"
        "print('then')\n"
    )
    assert _stdout(code) == "kept\nthen\n"


def _toy_sqpmethod(raise_on_failure):
    """min (x0 - 1)^2 + 100 (x1 - x0^2)^2 with x0 + x1 between lbg and ubg, bound to numpy arrays, 1 s a call."""
    import casadi as ca

    from controller.bound_function import BoundFunction
    from controller.solvers import make_solver, without_qpoases_banner
    x = ca.SX.sym("x", 2)
    nlp = {"x": x, "f": (x[0] - 1) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2, "g": x[0] + x[1]}
    ticks = iter(range(100))
    with without_qpoases_banner():  # the call's memory makes a qpOASES object, which prints its licence
        return BoundFunction(make_solver("sqpmethod", nlp, raise_on_failure=raise_on_failure),
                             clock=lambda: float(next(ticks)))


def test_sqpmethod_told_to_raise_raises_exactly_when_it_does_not_succeed():
    import math

    from controller.solvers import NOT_SUCCEEDED, QUIET_SUCCESS
    solver = _toy_sqpmethod(raise_on_failure=True)
    x, *_ = solver(0.0, 0.0, -10.0, 10.0, -1e9, 1e9, 0.0, 0.0)  # x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0
    assert solver.stats()["success"] and solver.stats()["return_status"] == QUIET_SUCCESS["sqpmethod"]
    np.testing.assert_allclose(x, [1.0, 1.0], atol=1e-6)
    solver.outputs[0][:] = -7.0
    with pytest.raises(RuntimeError, match=NOT_SUCCEEDED):  # x within [-10, -9] cannot make x0 + x1 >= 5
        solver(0.0, 0.0, -10.0, -9.0, 5.0, 6.0, 0.0, 0.0)
    assert not solver.stats()["success"] and solver.stats()["return_status"] != QUIET_SUCCESS["sqpmethod"]
    assert not np.any(solver.outputs[0] == -7.0)  # its last iterate written all the same
    assert solver.wall_s == 1.0 and not math.isnan(solver.wall_s)
    quiet = _toy_sqpmethod(raise_on_failure=False)  # the same failure, returned
    quiet(0.0, 0.0, -10.0, -9.0, 5.0, 6.0, 0.0, 0.0)
    assert quiet.stats()["return_status"] == solver.stats()["return_status"]


@pytest.mark.parametrize("solver", [s for s in SOLVERS if s != "sqpmethod"])
def test_only_sqpmethod_can_be_told_to_raise_on_failure(solver):
    import casadi as ca

    from controller.solvers import make_solver
    x = ca.SX.sym("x")
    with pytest.raises(ValueError, match="cannot raise on failure"):
        make_solver(solver, {"x": x, "f": x**2}, raise_on_failure=True)


def test_a_solver_that_raised_goes_on_as_one_that_returned():
    """Solves in a row, one failing among them: the raising solver's outputs, warm starts and statuses are those of the
    solver that returns, bit for bit (the failed call leaves its memory as the returning one's)."""
    raising, returning = _toy_sqpmethod(raise_on_failure=True), _toy_sqpmethod(raise_on_failure=False)
    feasible, infeasible = (-10.0, 10.0, -1e9, 1e9), (-10.0, -9.0, 5.0, 6.0)  # lbx, ubx, lbg, ubg
    for k, bounds in enumerate([feasible, infeasible, feasible, infeasible, feasible]):
        lam = (0.0, 0.0) if k == 0 else (returning.outputs[3].copy(), returning.outputs[4].copy())  # lam_x, lam_g
        x0 = 0.3 * k if k % 2 == 0 else returning.outputs[0].copy()
        try:
            raising(x0, 0.0, *bounds, *lam)
            raised = False
        except RuntimeError:
            raised = True
        returning(x0, 0.0, *bounds, *lam)
        assert raised == (bounds is infeasible) == (not returning.stats()["success"])
        assert raising.stats()["return_status"] == returning.stats()["return_status"]
        assert all(np.array_equal(a, b) for a, b in zip(raising.outputs, returning.outputs))


def test_solver_stats_must_be_a_boolean():
    from controller.settings import NmpcSettings
    with pytest.raises(ValueError, match="solver_stats"):
        NmpcSettings(solver_stats=1)
