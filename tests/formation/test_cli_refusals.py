"""Bad command-line input stops every command with one line and exit code 2, never a traceback."""


import pytest

from formation.cli.main import main
from tests.paths import SCENARIOS

ARROW = str(SCENARIOS / "paper_arrow.toml")


@pytest.mark.parametrize("argv, says", [
    (["run", ARROW, "--delay-max", "-1"], "d_max must be an integer >= 0"),
    (["run", ARROW, "--speedup", "2"], "--speedup applies to --transport mavlink only"),
    (["sitl", ARROW, "--plant", "kinematic", "--deadline", "0", "--duration", "1"], "deadline_s must be > 0"),
    (["sitl", ARROW, "--plant", "kinematic", "--base-port", "80", "--duration", "1"], "base port must be in"),
    (["agent", ARROW, "--vehicle", "9", "--mavlink", "udpin:127.0.0.1:1"], "--vehicle must be 1..5"),
    (["agent", ARROW, "--vehicle", "1", "--mavlink", "udpin:127.0.0.1:1", "--speedup", "0"], "--speedup must be > 0"),
    (["playback", ARROW, "--out", "udpout:127.0.0.1:1", "--speed", "0"], "--speed must be > 0"),
    (["bench-report", "/nonexistent.tlog"], "bench-report /nonexistent.tlog"),
    (["identify-airframe", "jsbsim:B52"], "unknown aircraft 'B52'"),
], ids=["delay", "speedup-inprocess", "deadline", "port", "vehicle", "agent-speedup", "playback-speed",
        "bench-report", "aircraft"])
def test_refusals(argv, says, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_report_refuses_to_overwrite_its_own_tlogs(tmp_path, capsys):
    run = tmp_path / "run"
    (run / "tlogs").mkdir(parents=True)
    (run / "tlogs" / "vehicle1.tlog").write_bytes(b"\x00" * 20)
    assert main(["report", str(run), "--out", str(run)]) == 2
    assert "holds the tlogs being read" in capsys.readouterr().err
    assert (run / "tlogs" / "vehicle1.tlog").exists()
