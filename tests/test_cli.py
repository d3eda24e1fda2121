"""The `hyperguider` command line: listing, headless planning, JSON output, clear errors."""

from __future__ import annotations

import json
import subprocess

import pytest
from _proc import child_env, python

from hyperguider.cli import main


def test_scenes_lists_builtins(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for name in ("stairs10", "cluttered", "multiterrain", "two-level"):
        assert name in out


def test_robots_lists_the_quadrupeds(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in ("go1", "a1", "solo12", "anymal_c", "hyq"):
        assert name in out


def test_plan_global_only_prints_cost_cells_expansions_time(capsys):
    assert main(["plan", "--scene", "stairs10", "--global-only"]) == 0
    out = capsys.readouterr().out
    assert "global path: cost" in out and "cells" in out and "expansions" in out and "ms" in out


def test_plan_prints_table_and_writes_json(tmp_path, capsys):
    out_file = tmp_path / "run.json"
    code = main(["plan", "--scene", "stairs10", "--max-iterations", "6", "--json", str(out_file)])
    assert code == 0
    out = capsys.readouterr().out
    assert "iter" in out and "requests" in out and "converged" in out
    doc = json.loads(out_file.read_text())
    assert doc["scene"] == "stairs10" and doc["robot"] == "go1"
    assert set(doc) >= {"scene", "robot", "converged", "total_time_s", "iterations"}
    it = doc["iterations"][0]
    assert set(it) == {
        "index",
        "time_s",
        "path_states",
        "requests",
        "position_weights",
        "action_weights",
        "reached_goal",
        "stop_reason",
    }
    assert doc["converged"] and doc["iterations"][-1]["requests"] == 1
    assert doc["stop"] == "converged" and doc["iterations"][-1]["stop_reason"] == "reached"


def test_plan_with_an_obstacle_changes_the_path(capsys):
    assert main(["plan", "--scene", "stairs10", "--global-only"]) == 0
    free = capsys.readouterr().out
    # A wall across the ground between start and stairs, leaving a gap at one side.
    assert (
        main(
            ["plan", "--scene", "stairs10", "--global-only", "--obstacle=-0.5,-0.2,0.3,0.2,2.2,0.6"]
        )
        == 0
    )
    blocked = capsys.readouterr().out
    cost = [float(t.split("cost ")[1].split()[0]) for t in (free, blocked)]
    assert cost[1] > cost[0]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["plan", "--scene", "no-such-scene"], "no-such-scene"),
        (["plan", "--robot", "no-such-robot", "--global-only"], "no-such-robot"),
    ],
)
def test_bad_input_gives_a_clear_error(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("hyperguider: error:") and message in err


def test_malformed_scene_file_names_file_and_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scene]\nname = "x"\nvoxel_size = -1\n')
    assert main(["plan", "--scene", str(bad), "--global-only"]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "voxel_size" in err


def test_bad_obstacle_argument_is_rejected_by_the_parser():
    proc = subprocess.run(
        python("-m", "hyperguider.cli", "plan", "--obstacle", "1,2,nan,1,1,1"),
        env=child_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "obstacle" in proc.stderr
