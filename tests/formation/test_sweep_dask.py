"""formation sweep on Dask distributed: the same seeds give the same runs as the process pool; refusals are one line."""

import io
import json
import os
import time
from pathlib import Path

import pytest

from formation.cli.main import main
from formation.run.executors import ExecutorChoice, ExecutorUnavailable, open_executor, results_as_completed
from formation.run.sweep import fly_seeds, run_sweep
from tests.paths import ROOT, SCENARIOS

TIMING_KEYS = {"median_ms", "p99_ms", "max_ms"}
"""The solver's timing figures, which differ from run to run; every other figure of a run must not."""


def _short_scenario(tmp_path: Path, duration_s: float = 20.0) -> Path:
    text = (SCENARIOS / "paper_arrow.toml").read_text(encoding="utf-8")
    assert "duration_s = 200.0" in text
    path = tmp_path / "short.toml"
    path.write_text(text.replace("duration_s = 200.0", f"duration_s = {duration_s}"), encoding="utf-8")
    return path


def _without_timing(metrics: dict) -> dict:
    out = {k: v for k, v in metrics.items() if k != "wall_time_s"}
    out["solver"] = {k: v for k, v in metrics["solver"].items() if k not in TIMING_KEYS}
    return out


def _by_run(runs: list[dict]) -> dict:
    return {(m["penalty"], m["seed"]): _without_timing(m) for m in runs}


def _where_formation_is() -> str:
    import formation

    return str(Path(formation.__file__).resolve().parents[1])


@pytest.fixture
def workers_see_this_checkout(monkeypatch):
    """Dask's worker processes are spawned, not forked: they import the project the way PYTHONPATH says."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))


@pytest.mark.slow
def test_a_local_dask_cluster_flies_the_same_runs_as_the_process_pool(tmp_path, workers_see_this_checkout):
    pytest.importorskip("distributed")
    scenario = _short_scenario(tmp_path)
    common = dict(seeds=[1, 2], penalties=["safe"], solver=None)
    dask = ExecutorChoice(jobs=2, dask=True)
    with open_executor(dask) as executor:  # the workers fly this checkout's code, as the pool does
        assert [where for _, where in results_as_completed(executor, _where_formation_is, [()])] == [str(ROOT)]

    out = {}
    for name, choice in (("pool", ExecutorChoice(jobs=2)), ("dask", dask)):
        stream = io.StringIO()
        out[name] = _by_run(fly_seeds(scenario, executor=choice, stream=stream, **common))
        lines = stream.getvalue().splitlines()
        assert len(lines) == 3 and lines[1].startswith("  [  1/2] safe") and lines[2].startswith("  [  2/2] safe")
        assert ("local Dask cluster of 2" in lines[0]) == (name == "dask"), lines[0]
    assert set(out["pool"]) == {("safe", 1), ("safe", 2)}
    assert out["dask"] == out["pool"]
    first, second = out["pool"][("safe", 1)], out["pool"][("safe", 2)]
    assert first["min_separation_m"] != second["min_separation_m"]  # the seeds differ: equality above says something
    assert first["solver"]["solves"] == 5 * 40

    summaries = {}
    for name, extra in (("pool", {}), ("dask", {"dask": True})):
        run_sweep(scenario, out_dir=tmp_path / name, jobs=2, stream=io.StringIO(), **common, **extra)
        summaries[name] = (tmp_path / name / "summary.json").read_text(encoding="utf-8")
    assert summaries["dask"] == summaries["pool"]
    assert [r["seed"] for r in json.loads(summaries["dask"])["runs"]] == [1, 2]


@pytest.mark.slow
def test_a_run_that_raises_on_a_worker_makes_the_sweep_raise(tmp_path, workers_see_this_checkout):
    pytest.importorskip("distributed")
    missing = tmp_path / "missing.toml"
    with pytest.raises(Exception, match="missing.toml"):
        fly_seeds(missing, seeds=[1], penalties=["safe"], solver=None, executor=ExecutorChoice(jobs=1, dask=True),
                  stream=io.StringIO())


@pytest.mark.slow
def test_the_cli_sweeps_on_a_running_scheduler(tmp_path, capsys, workers_see_this_checkout):
    distributed = pytest.importorskip("distributed")
    scenario = _short_scenario(tmp_path)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        argv = ["sweep", str(scenario), "--seeds", "2", "--scheduler", cluster.scheduler_address,
                "--out", str(tmp_path / "out")]
        assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"sweeping 2 runs (2 seeds x safe) on the Dask scheduler {cluster.scheduler_address} " \
                       "(1 workers, 1 threads)"
    assert lines[1].startswith("  [  1/2] safe") and lines[2].startswith("  [  2/2] safe")
    assert [r["seed"] for r in json.loads((tmp_path / "out" / "summary.json").read_text())["runs"]] == [1, 2]


@pytest.mark.slow
def test_a_scheduler_without_workers_is_refused_not_waited_for():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=True, dashboard_address=None) as cluster:
        start = time.monotonic()
        with pytest.raises(ExecutorUnavailable, match="the Dask scheduler has no worker after 1 s"):
            with open_executor(ExecutorChoice(scheduler=cluster.scheduler_address, connect_timeout_s=1.0)):
                pass
        assert time.monotonic() - start < 4.0


def test_an_unreachable_scheduler_is_one_line_and_quick(capsys, tmp_path):
    start = time.monotonic()
    argv = ["sweep", str(_short_scenario(tmp_path)), "--seeds", "2", "--scheduler", "tcp://127.0.0.1:1",
            "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    assert time.monotonic() - start < 5.0
    err = capsys.readouterr().err
    assert err.startswith("formation: error: --scheduler tcp://127.0.0.1:1: cannot reach the Dask scheduler"), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, says", [
    (["--scheduler", "nonsense"], "not an address of the form tcp://HOST:PORT"),
    (["--scheduler", "tcp://127.0.0.1:1", "--jobs", "2"], "with --scheduler the scheduler's workers run the tasks"),
    (["--jobs", "0"], "--jobs must be >= 1, got 0"),
], ids=["address", "jobs-with-scheduler", "jobs"])
def test_executor_refusals(argv, says, capsys, tmp_path):
    for command in ("sweep", "weather"):
        assert main([command, str(SCENARIOS / "paper_arrow.toml"), "--out", str(tmp_path / command), *argv]) == 2
        err = capsys.readouterr().err
        assert says in err and len(err.strip().splitlines()) == 1, err


def test_dask_asked_for_but_not_installed(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name.split(".")[0] in ("dask", "distributed"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    with pytest.raises(ExecutorUnavailable, match=r"Dask is not installed: pip install 'dask\[distributed\]'"):
        with open_executor(ExecutorChoice(dask=True)):
            pass


@pytest.mark.parametrize("field, value, says", [
    ("jobs", 0, "ExecutorChoice.jobs = 0: must be >= 1"),
    ("scheduler", " ", "ExecutorChoice.scheduler = ' ': must be an address"),
    ("connect_timeout_s", 0.0, "ExecutorChoice.connect_timeout_s = 0.0: must be > 0"),
])
def test_executor_choice_refuses_bad_values(field, value, says):
    with pytest.raises(ValueError, match=says.replace("(", r"\(").replace(")", r"\)")):
        ExecutorChoice(**{field: value})
