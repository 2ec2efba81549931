"""The import rules are the architecture: each package may import only what its rule allows.

- mission/: the plan every part agrees on; numpy only.
- mavlink/: the one MAVLink layer; pymavlink, and no other package of the project.
- native/: C compiled once per machine and kept; the standard library only.
- controller/: the pure algorithm; numpy, casadi and mission. No sockets, no clocks, no pymavlink.
- agent/: the controller flying over MAVLink; controller, mission, mavlink (pymavlink only through mavlink/), native.
- sim/: the plants; numpy, jsbsim, mission, native.
- bridge/: the simulated autopilots; sim, mission, mavlink, native (never controller, nor the agent).
- formation/: the bench; everything of the project, pymavlink only through mavlink/, JSBSim only through sim/,
  pyulog (PX4 ULog files, read by formation/logs/), and dask/distributed (optional: sweeps on Dask,
  formation/run/executors.py).
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from tests.paths import ROOT

STDLIB = set(sys.stdlib_module_names)
PROJECT = {"mission", "mavlink", "native", "controller", "agent", "sim", "bridge", "formation"}
ALLOWED = {
    "mission": {"numpy"},
    "mavlink": {"pymavlink"},
    "native": set(),
    "controller": {"numpy", "casadi", "mission"},
    "agent": {"numpy", "controller", "mission", "mavlink", "native"},
    "sim": {"numpy", "jsbsim", "mission", "native"},
    "bridge": {"numpy", "sim", "mission", "mavlink", "native"},
    "formation": {"numpy", "matplotlib", "pyulog", "dask", "distributed", "mission", "mavlink", "native", "controller",
                  "agent", "sim", "bridge"},
}
FORBIDDEN_STDLIB = {
    # the pure controller reads no clock, opens no socket or process, starts no thread: its step is a function
    "controller": {"socket", "select", "selectors", "subprocess", "threading", "multiprocessing", "time", "asyncio"},
}


def imported_modules(path: Path) -> set[str]:
    """Top-level names of every absolute import in ``path`` (relative imports are refused below)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            found.add("." if node.level else node.module.split(".")[0])
    return found - {"__future__"}


def violations(package: str) -> dict[str, list[str]]:
    """Per module of ``package``, the imports its rule does not allow."""
    allowed = (ALLOWED[package] | STDLIB | {package}) - FORBIDDEN_STDLIB.get(package, set())
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        bad = sorted(imported_modules(path) - allowed)
        if bad:
            out[str(path.relative_to(ROOT))] = bad
    return out


def test_every_package_has_a_rule():
    packages = {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file()} - {"tests"}
    assert packages == set(ALLOWED) == PROJECT


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_import_rule(package):
    assert violations(package) == {}


def test_the_rules_keep_the_direction_of_the_mission():
    """controller/ must fly a real aircraft: it reaches neither the simulator nor the bridge, even indirectly."""
    def reach(package, seen=()):
        deps = ALLOWED[package] & PROJECT
        return deps | {d2 for d in deps if d not in seen for d2 in reach(d, seen + (package,))}
    assert not reach("controller") & {"sim", "bridge", "agent", "formation", "mavlink"}
    assert not reach("agent") & {"sim", "bridge", "formation"}
    assert not (reach("sim") | reach("bridge")) & {"controller", "agent", "formation"}


def test_the_checker_sees_forbidden_imports(tmp_path, monkeypatch):
    probe = tmp_path / "controller" / "probe.py"
    probe.parent.mkdir()
    (probe.parent / "__init__.py").write_text("")
    probe.write_text("import os\nimport time\nfrom sim.truth import TruthMonitor\n"
                     "from pymavlink import mavutil\nfrom . import x\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert violations("controller") == {"controller/probe.py": [".", "pymavlink", "sim", "time"]}


@pytest.mark.slow  # a fresh interpreter importing the CLI, casadi and an NMPC build
def test_an_agent_process_loads_no_simulator_and_no_bridge():
    """What `formation agent` imports to fly: controller/, agent/, mission/ and mavlink/, never sim/ or bridge/ (nor JSBSim)."""
    code = (
        "import sys\n"
        "from formation.cli import build_parser\n"
        "from formation.scenario import load_scenario\n"
        "import agent.client, agent.neighbour_link, controller\n"
        "s = load_scenario('light_arrow', check_plant_spec=False)\n"
        "controller.FormationNmpc(s.nmpc, s.mission(0))\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('sim', 'bridge', 'jsbsim'))\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_the_pure_controller_loads_no_mavlink_and_no_sockets():
    code = ("import sys\nfrom controller import FormationNmpc, ProblemCache, NmpcSettings, VehicleMission\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('pymavlink', 'mavlink', 'socket', 'agent', 'sim')))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_the_bridge_and_a_mavlink_run_command_load_no_casadi():
    """The bridge (``formation sitl``) and a MAVLink run's own command read the scenario's settings but never solve:
    they start without casadi or the NMPC (the ``controller`` package imports its names on first use)."""
    code = ("import sys\nimport formation.cli.main, formation.run.sitl, formation.run.over_mavlink\n"
            "from formation.scenario import load_scenario\n"
            "load_scenario('paper_arrow').with_overrides(plant='jsbsim')\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'casadi' or m == 'controller.nmpc'))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
