"""Building a controller is silent on stdout (qpOASES' licence banner is dropped), and nothing else is lost."""

import subprocess
import sys
from pathlib import Path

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
