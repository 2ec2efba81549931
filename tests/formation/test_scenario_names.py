"""Shipped scenarios are found by name from any directory, as a non-editable install needs."""

import pytest

from formation.scenario import ScenarioError, builtin_scenarios, load_scenario
from tests.paths import SCENARIOS


def test_a_name_loads_the_shipped_file_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert builtin_scenarios() == ["arrow20", "grid50", "light_arrow", "paper_arrow", "paper_sharp_turn"]
    by_name = load_scenario("paper_arrow")
    assert by_name == load_scenario(SCENARIOS / "paper_arrow.toml")
    assert by_name.path.is_file() and by_name.name == "paper_arrow"


def test_a_local_file_wins_over_a_shipped_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = (SCENARIOS / "paper_arrow.toml").read_text(encoding="utf-8").replace("seed = 1", "seed = 7", 1)
    (tmp_path / "paper_arrow").write_text(text, encoding="utf-8")
    assert load_scenario("paper_arrow").seed == 7


def test_an_unknown_name_lists_the_shipped_ones(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError, match=r"^nosuch: no such file, and no shipped scenario of that name "
                                            r"\(shipped: arrow20, grid50, light_arrow, paper_arrow, paper_sharp_turn\)$"):
        load_scenario("nosuch")
    with pytest.raises(ScenarioError, match=r"nosuch\.toml: cannot read: "):
        load_scenario("nosuch.toml")
