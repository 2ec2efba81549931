"""The NLP solvers the NMPC can use, with options for small, warm-started problems.

Building a solver prints nothing on stdout. qpOASES (the QP solver of ``sqpmethod``) prints
its licence each time casadi creates one of its QP objects, in the object's constructor,
before casadi can hand it ``printLevel: "none"``; no option reaches that print. casadi routes
the text through Python's ``sys.stdout``, so :func:`make_solver` captures stdout while it
builds, drops that banner and passes anything else on.
"""

from __future__ import annotations

import contextlib
import io
import re
import sys
from types import MappingProxyType
from typing import TYPE_CHECKING, Iterator

if TYPE_CHECKING:
    import casadi as ca

__all__ = ["SOLVERS", "COMPILABLE", "ITERATE_STATUSES", "QUIET_SUCCESS", "NOT_SUCCEEDED", "CONVEXIFY_OPTIONS",
           "make_solver", "without_qpoases_banner"]

SOLVERS = ("sqpmethod", "sqp-rti", "ipopt", "uno")
"""``sqp-rti`` is the real-time iteration: one Gauss-Newton SQP step per control step, warm-started."""

COMPILABLE = frozenset({"sqpmethod", "sqp-rti", "ipopt"})
"""The solvers that load an NLP from a compiled library (``controller.native``); uno asks the library for a
derivative casadi cannot build from it (``nlp_grad_l``), so uno stays interpreted."""

ITERATE_STATUSES = frozenset({
    "Maximum_Iterations_Exceeded",  # sqpmethod, ipopt: stopped on the limit (every sqp-rti step ends so)
    "Search_Direction_Becomes_Too_Small",  # sqpmethod: the step is below its tolerance
    "Solved_To_Acceptable_Level",  # ipopt
    "Maximum_CpuTime_Exceeded",  # ipopt
})
"""Return statuses after which the last iterate is usable if it is primal-feasible (see ``FormationNmpc``)."""

NOT_SUCCEEDED = "nlpsol process failed"
"""What casadi's error says when a solver told to raise on failure (``error_on_fail``) did not succeed."""

QUIET_SUCCESS = MappingProxyType({"sqpmethod": "Solve_Succeeded"})
"""The solvers that can be told to raise on every solve that does not succeed (casadi's ``error_on_fail``), with
the status of the one that does: casadi's sqpmethod sets ``success`` only together with ``Solve_Succeeded``
(its convergence test). A call that returns has then succeeded, without reading the statistics. Not sqp-rti:
every step of it ends on the iteration limit; not ipopt: several of its statuses count as success."""

_QPOASES_BANNER = re.compile(
    r"\n?qpOASES -- An Implementation of the Online Active Set Strategy\.\n.*?"
    r"See the GNU Lesser General Public License for more details\.\n\n?",
    re.DOTALL,
)


CONVEXIFY_OPTIONS = MappingProxyType({
    # sqpmethod's Hessian has the exact curvature of the tracking residuals (``controller.problem``), which may be
    # indefinite: its eigenvalues are clipped to make it positive definite.
    "convexify_strategy": "eigen-clip",
    # casadi's symmetric Schur iteration stops at 200 by default, and then the convexification fails and so does
    # the solve (2 of 600 steps of the NMPC bench scene; casadi issue #2973); a 2N x 2N matrix converges well within.
    "max_iter_eig": 10_000,
})
"""sqpmethod's options for its convexified Hessian (``make_solver``); sqp-rti's Gauss-Newton one needs none."""


def _options(name: str) -> tuple[str, dict]:
    # calc_lam_p: the multipliers of the parameters are never used, and computing them (a
    # reverse sweep over the ~150 parameters after every solve) took a third of the call.
    common = {"print_time": False, "record_time": True, "error_on_fail": False, "calc_lam_p": False}
    if name in ("sqpmethod", "sqp-rti"):
        return "sqpmethod", {
            **common,
            # qpOASES (dense active set): qrqp stalls on this problem's degenerate active sets
            # (box and rate limits active together) and reports "search direction too small".
            "qpsol": "qpoases",
            "qpsol_options": {"error_on_fail": False, "printLevel": "none", "sparse": False},
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "max_iter": 1 if name == "sqp-rti" else 30,
            "tol_pr": 1e-6,
            "tol_du": 1e-6,
            **({} if name == "sqp-rti" else CONVEXIFY_OPTIONS),
        }
    if name == "ipopt":
        return "ipopt", {
            **common,
            "ipopt": {
                "print_level": 0,
                "sb": "yes",
                "max_iter": 100,
                "tol": 1e-6,
                "warm_start_init_point": "yes",
                "mu_init": 1e-3,
            },
        }
    if name == "uno":
        return "uno", {**common, "uno": {"preset": "filtersqp", "print_solution": False, "logger": "SILENT"}}
    raise ValueError(f"unknown solver {name!r}; choose one of {', '.join(SOLVERS)}")


def make_solver(name: str, nlp: dict | str, gauss_newton_hessian: ca.Function | None = None,
                raise_on_failure: bool = False) -> ca.Function:
    """``nlpsol`` for ``nlp`` (its expressions, or the path of a compiled library of its Functions,
    ``controller.native``) with the project's options for solver ``name``.

    ``raise_on_failure`` (only for a solver of ``QUIET_SUCCESS``; ValueError for the others): the call raises
    RuntimeError (its message holding ``NOT_SUCCEEDED``) after every solve that does not succeed, its outputs
    written as always.

    ``gauss_newton_hessian`` (signature of casadi's ``nlp_hess_l``: the project's Hessian,
    ``controller.problem``) replaces the exact Hessian of the Lagrangian in the SQP solvers;
    sqpmethod convexifies it (``CONVEXIFY_OPTIONS``); ipopt keeps its exact Hessian.
    """
    import casadi as ca  # here, not at the top: the constants above are read by processes that never solve

    plugin, options = _options(name)
    if raise_on_failure:
        if name not in QUIET_SUCCESS:
            raise ValueError(f"solver {name!r} cannot raise on failure; only {', '.join(QUIET_SUCCESS)} can")
        options = {**options, "error_on_fail": True}
    if gauss_newton_hessian is not None and plugin == "sqpmethod":
        options = {**options, "hess_lag": gauss_newton_hessian}
    with without_qpoases_banner():
        return ca.nlpsol(f"nmpc_{name.replace('-', '_')}", plugin, nlp, options)


@contextlib.contextmanager
def without_qpoases_banner() -> Iterator[None]:
    """Capture stdout meanwhile; afterwards write out what was printed, minus qpOASES' licence.

    ``sys.stdout`` is process-wide: text another thread prints meanwhile is delayed to the end
    of the block, not lost, and controllers should not be built from several threads at once.
    """
    captured = io.StringIO()
    try:
        with contextlib.redirect_stdout(captured):
            yield
    finally:
        rest = _QPOASES_BANNER.sub("", captured.getvalue())
        if rest:
            sys.stdout.write(rest)
