"""The import direction is the architecture: controller/ flies real aircraft."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {"controller": {"sim", "bridge", "formation"}, "sim": {"controller", "formation"},
             "bridge": {"controller", "formation"}, "mission": {"controller", "sim", "bridge", "formation"}}


def imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_import_direction(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"{package}/ has no modules"
    bad = {str(f.relative_to(ROOT)): sorted(imported_packages(f) & FORBIDDEN[package]) for f in files}
    assert {f: b for f, b in bad.items() if b} == {}


def test_checker_sees_a_forbidden_import(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("import os\nfrom sim.truth import TruthMonitor\n")
    assert "sim" in imported_packages(probe)


def test_an_agent_process_loads_no_simulator_and_no_bridge():
    """What `formation agent` imports to fly: controller/ and mission/, never sim/ or bridge/ (nor JSBSim)."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from formation.cli import build_parser\n"
        "from formation.scenario import load_scenario\n"
        "import agent.client, agent.neighbour_link, controller.nmpc\n"
        "s = load_scenario('light_arrow', check_plant_spec=False)\n"
        "controller.nmpc.FormationNmpc(s.nmpc, s.mission(0))\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('sim', 'bridge', 'jsbsim'))\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
