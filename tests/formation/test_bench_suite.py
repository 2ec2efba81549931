"""formation bench: the profile summary puts each kind of work where it belongs; the suite writes JSON and Markdown."""

import json
import time

import casadi as ca
import pytest

from formation.bench.profiling import KINDS, profiled, summarise_profiles
from formation.cli import main
from tests.paths import SCENARIOS


def _work() -> int:
    x = ca.SX.sym("x", 40)
    f = ca.Function("f", [x], [ca.sumsqr(ca.sin(x) * ca.cos(x))])
    for _ in range(3000):
        f(1.0)
    time.sleep(0.3)
    return 0


def test_the_profile_summary_splits_a_process_into_kinds_of_work(tmp_path):
    assert profiled(_work, tmp_path, "agent") == 0
    roles = summarise_profiles(tmp_path)
    agents = roles["agents"]
    assert agents["processes"] == 1
    assert agents["waiting"] == pytest.approx(0.3, abs=0.05)  # the sleep
    assert agents["solves"] > 0.0  # casadi's compiled code
    assert sum(agents[k] for k in KINDS) == pytest.approx(agents["total_s"], rel=1e-6)


def test_a_profile_is_written_when_the_command_fails(tmp_path):
    def broken():
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        profiled(broken, tmp_path, "sitl")
    assert len(list(tmp_path.glob("sitl-*.prof"))) == 1 and "bridge" in summarise_profiles(tmp_path)


def test_the_run_command_is_named_apart_from_the_bridge_and_the_agents(tmp_path):
    for name in ("run", "agent", "sitl"):  # one process here: one file per command
        profiled(lambda: 0, tmp_path, name)
    roles = summarise_profiles(tmp_path)
    assert {r: roles[r]["processes"] for r in roles} == {"run command": 1, "agents": 1, "bridge": 1}


@pytest.mark.slow
@pytest.mark.jsbsim
def test_bench_without_mavlink_writes_its_figures_as_json_and_markdown(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", str(SCENARIOS / "paper_arrow.toml"), "--solver", "sqp-rti", "--repeats", "1", "--no-mavlink",
                 "--out", str(out)]) == 0
    figures = json.loads(out.read_text())
    assert [r["solver"] for r in figures["step"]] == ["sqp-rti"]
    assert [(r["plant"], r["plant_process"]) for r in figures["inprocess"]] == \
        [("kinematic", False), ("jsbsim:A4", False), ("jsbsim:A4", True)]
    assert all(r["repeats"] == 1 and r["wall_s"] > 0 for r in figures["inprocess"])
    assert "mavlink" not in figures and "scale" not in figures
    markdown = out.with_suffix(".md").read_text()
    assert "| sqp-rti |" in markdown and "| jsbsim:A4 |" in markdown and "its aircraft in a child process" in markdown


def test_bench_refuses_bad_counts(capsys):
    assert main(["bench", str(SCENARIOS / "paper_arrow.toml"), "--repeats", "0"]) == 2
    assert main(["bench", str(SCENARIOS / "paper_arrow.toml"), "--scale", "0"]) == 2
    assert "--scale" in capsys.readouterr().err


def test_a_bound_functions_evaluation_counts_as_solves(tmp_path):
    """The controller calls its Functions through bound buffers (``controller.bound_function``), a C call cProfile
    does not list on its own: its time is the caller's own, and that is the solve's."""
    from controller.bound_function import BoundFunction

    x = ca.SX.sym("x", 200)
    y = x
    for _ in range(60):
        y = ca.sin(y) * 1.0001 + ca.cos(y)
    bound = BoundFunction(ca.Function("f", [x], [ca.sum1(y)]))

    def work() -> int:
        for _ in range(300):
            bound(1.0)
        return 0

    profiled(work, tmp_path, "agent")
    agents = summarise_profiles(tmp_path)["agents"]
    assert agents["solves"] > 4 * agents["other Python"]
