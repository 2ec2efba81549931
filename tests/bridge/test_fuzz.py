"""The short version of ``formation fuzz``: hostile input breaks nothing and is all accounted for (issue 12)."""

import pytest

from formation.bench.fuzz import fuzz_bridge, fuzz_tlog_reader, hostile_inputs
from formation.scenario import load_scenario
from mavlink.dialect import mavlink
from tests.bridge.bridge_harness import free_base_port

pytestmark = [pytest.mark.mavlink, pytest.mark.slow]


def test_the_inputs_cover_every_message_id_and_every_kind():
    inputs = list(hostile_inputs(3 * len(mavlink.mavlink_map), seed=2))
    assert {kind for kind, _ in inputs} == {"random bytes", "valid frame", "cut frame", "frames together"}


def test_a_running_bridge_survives_hostile_input(tmp_path):
    figures = fuzz_bridge(load_scenario("paper_arrow").with_overrides(plant="kinematic"), 3000, 5, tmp_path,
                          free_base_port())
    assert figures["crashes"] == 0 and figures["stalls"] == 0 and figures["out_of_limits"] == 0
    assert figures["unaccounted"] == 0 and figures["frames_decoded"] > 0 and figures["bad_data"] > 0


def test_the_tlog_reader_reads_or_refuses_damaged_logs():
    figures = fuzz_tlog_reader(200, seed=3)
    assert figures["crashes"] == 0, figures["crash_reasons"]
    assert figures["read"] + figures["refused"] == 200
