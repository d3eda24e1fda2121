"""Experiments: a small study on the local pool and on a local Ray gives the same non-timing
figures, --resume skips finished trials, crashed / dead / hung trials are recorded and the
batch goes on, and the CLI writes report folders (guided from the scene's scripted boxes)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _misbehave import misbehave

from hyperguider.cli import main
from hyperguider.experiments import (
    LocalExecutor,
    RayExecutor,
    RunOptions,
    TrialSpec,
    non_timing,
    study,
)
from hyperguider.experiments.operators import bootstrap_ci, draw_boxes, weight_clusters
from hyperguider.scene import load_scene

# A small pit between start and goal, crossed on two stepping stones joined by a 5 cm spine:
# the global map (heading-aware or not) checks support under the trunk's centre only, so the
# spine looks walkable, and only the feet find the gaps, one failed step after another (the
# autonomous run learns weights at the pit's edge and does not reach the goal within 10
# requests). The way round is the 0.8 m of floor north of the pit; a box over the pit sends
# the path there (1 request). (The dog-leg this scene was before, a passage the trunk enters
# and the body cannot turn in, the heading-aware map walks round at once, learning nothing.)
TINY = """
[scene]
name = "tiny-stones"
voxel_size = 0.05
robot = "go1"

[scene.ground]
min = [-1.0, -1.4]
max = [2.6, 1.6]

[scene.start]
position = [-0.6, 0.0, 0.28]

[scene.goal]
position = [2.2, 0.0, 0.28]

[[gap]]
name = "pit"
min = [0.4, -1.4]
max = [1.2, 0.8]
depth = 0.5

[[box]]
name = "spine"
center = [0.8, 0.0, -0.25]
size = [0.8, 0.05, 0.5]

[[box]]
name = "stone-1"
center = [0.6, 0.0, -0.25]
size = [0.15, 0.35, 0.5]

[[box]]
name = "stone-2"
center = [1.0, 0.0, -0.25]
size = [0.15, 0.35, 0.5]

[[operator_box]]
name = "over-the-pit"
center = [0.8, -0.3, 0.2]
size = [1.0, 2.4, 0.8]
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("scenes") / "tiny.toml"
    path.write_text(TINY)
    return str(path)


# Global plan requests per iteration: 10 keep a trial about a second of planning on a quiet
# machine, and the autonomous run still learns positional weights for the operators to aim at
# (it does not reach the goal within them, which the study records and reports).
MAX_REQUESTS = "max_requests=10"


def _opts(out: Path, **kw) -> RunOptions:
    # One worker: each batch spawns one process, which pays seconds of imports and the robot's
    # load before its first trial (two trials in a row cost less than a second process).
    base = dict(
        out=out,
        workers=1,
        quiet=True,
        shots=False,
        max_iterations=2,
        timeout_s=300,
        params={"max_requests": 10},
    )
    return RunOptions(**{**base, **kw})


def _results(folder: Path) -> dict:
    return json.loads((folder / "results.json").read_text())


def _by_name(doc: dict) -> dict[str, dict]:
    return {t["name"]: t for t in doc["trials"]}


@pytest.mark.timeout(600)
def test_study_local_resume_and_ray_agree(tiny, tmp_path):
    # Two operators: the local pool runs them one after the other, Ray on its two CPUs.
    local = study(tiny, None, None, 2, 3, _opts(tmp_path / "local"))
    doc = _results(local)
    trials = _by_name(doc)
    assert set(trials) == {"autonomous", "operator-01", "operator-02"}
    assert all(t["status"] == "ok" for t in trials.values()), doc["notes"]
    auto = trials["autonomous"]["result"]
    assert auto["position_weights"] > 0  # so the operators below have clusters to aim at
    for k in range(1, 3):  # operators aim at learned weights
        boxes = trials[f"operator-0{k}"]["result"]["spec"]["boxes"]
        assert 1 <= len(boxes) <= 3
    assert doc["summary"]["figures"]["requests"]["guided"]["n"] == doc["summary"]["reached"]
    assert (local / "study.png").stat().st_size > 0
    assert "Fig. 9" in (local / "report.md").read_text()

    # --resume: every trial is in the log, so none runs again and the figures stay.
    log = local / "trials.jsonl"
    lines = log.read_text().count("\n")
    study(tiny, None, None, 2, 3, _opts(tmp_path / "local", resume=True))
    assert log.read_text().count("\n") == lines
    assert _results(local)["summary"] == doc["summary"]

    # The same study from the command line on Ray (`--executor ray` starts a local Ray, as
    # the README says), then a trial that crashes on it.
    import ray

    remote = tmp_path / "ray"
    argv = ["experiment", "study", "--scene", tiny, "--trials", "2", "--seed", "3"]
    argv += ["--out", str(remote), "--executor", "ray", "--quiet", "--no-shots"]
    argv += ["--max-iterations", "2", "--param", MAX_REQUESTS, "--timeout", "300"]
    try:
        assert main(argv) == 0
        assert ray.is_initialized()
        crashed = list(RayExecutor().run([TrialSpec("bad", "no-such-scene").to_dict()]))
    finally:
        ray.shutdown()
    on_ray = _by_name(_results(remote))
    assert {t["executor"] for t in on_ray.values()} == {"ray"}
    assert {t["executor"] for t in trials.values()} == {"local"}
    for name, t in trials.items():
        assert on_ray[name]["status"] == "ok"
        assert non_timing(on_ray[name]["result"]) == non_timing(t["result"]), name
    assert crashed[0]["status"] == "failed" and "SceneError" in crashed[0]["error"]


def test_a_crashing_trial_is_recorded_and_the_sweep_goes_on(tiny, tmp_path):
    folder = tmp_path / "sweep"
    argv = [
        "experiment",
        "sweep",
        "--scenes",
        f"no-such-scene,{tiny}",
        "--voxel-sizes",
        "0.05",
        "--out",
        str(folder),
        "--workers",
        "1",
        "--quiet",
        "--max-iterations",
        "2",
        "--param",
        MAX_REQUESTS,
    ]
    assert main(argv) == 0
    cells = _results(folder)["summary"]["cells"]
    assert [c["status"] for c in cells] == ["failed", "ok"]
    assert "no built-in scene" in cells[0]["error"]
    assert 1 <= cells[1]["iterations"] <= 2 and cells[1]["voxel_size"] == 0.05
    report = (folder / "report.md").read_text()
    assert "trial no-such-scene/default/0.05 failed" in report


def test_pool_records_dead_and_hung_workers_and_carries_on():
    specs = [TrialSpec(n, "x", seed=k).to_dict() for k, n in enumerate(["dies", "hangs", "ok"])]
    recs = {r["name"]: r for r in LocalExecutor(2, timeout_s=4).run(specs, fn=misbehave)}
    assert recs["dies"]["status"] == "failed" and recs["dies"]["error"]
    assert recs["hangs"]["status"] == "timeout"
    assert recs["ok"]["status"] == "ok" and recs["ok"]["result"] == {"seed": 2}


def test_cli_guided_uses_the_scene_files_boxes(tiny, tmp_path, capsys):
    assert load_scene(tiny).operator_boxes[0].name == "over-the-pit"
    out = tmp_path / "guided"
    rc = main(
        [
            "experiment",
            "guided",
            "--scene",
            tiny,
            "--out",
            str(out),
            "--quiet",
            "--no-shots",
            "--workers",
            "1",
            "--max-iterations",
            "2",
            "--param",
            MAX_REQUESTS,
        ]
    )
    assert rc == 0
    doc = _results(out)
    guided = _by_name(doc)["guided"]["result"]
    assert len(guided["spec"]["boxes"]) == 1
    assert np.allclose(guided["spec"]["boxes"][0][:3], [0.8, -0.3, 0.2])
    assert set(doc["summary"]) >= {"iteration1_time_s", "total_time_s", "final_states"}
    text = (out / "report.md").read_text()
    assert "Table II" in text and "(weights.png)" in text
    assert (out / "weights.png").exists() and (out / "requests.png").exists()


def test_cli_refuses_bad_boxes_and_options(tiny, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["experiment", "guided", "--scene", tiny, "--boxes", "1,2,3"])
    assert "expected cx,cy,cz" in capsys.readouterr().err
    rc = main(
        ["experiment", "study", "--scene", tiny, "--trials", "0", "--out", str(tmp_path / "s")]
    )
    assert rc == 2 and "--trials must be at least 1" in capsys.readouterr().err


def test_operators_draw_near_clusters_reproducibly_and_off_start_and_goal():
    rng = np.random.default_rng(5)
    a = rng.normal([1.0, 0.0, 0.3], 0.05, (30, 3))
    b = rng.normal([3.0, 1.0, 0.3], 0.05, (5, 3))
    xyz = np.vstack([a, b])
    w = np.r_[np.full(30, 2.0), np.full(5, 1.0)]
    clusters = weight_clusters(xyz, w)
    assert len(clusters) == 2 and clusters[0]["cells"] == 30
    assert np.allclose(clusters[0]["centre"][:2], [1.0, 0.0], atol=0.05)
    keep = [np.array([0.0, 0.0, 0.3]), np.array([4.0, 0.0, 0.3])]
    draws = [
        draw_boxes(clusters, np.random.default_rng([7, k]), standing_height=0.28, keep_clear=keep)
        for k in range(20)
    ]
    again = [
        draw_boxes(clusters, np.random.default_rng([7, k]), standing_height=0.28, keep_clear=keep)
        for k in range(20)
    ]
    assert draws == again
    assert {len(d) for d in draws} <= {1, 2, 3} and len({len(d) for d in draws}) > 1
    for boxes in draws:
        for cx, cy, cz, sx, sy, sz, _ in boxes:
            near = min(np.hypot(cx - c["centre"][0], cy - c["centre"][1]) for c in clusters)
            assert near < 0.5
            assert cz - sz / 2 < 0.3 - 0.28 < cz + sz / 2  # reaches down to the floor
            for q in keep:
                assert abs(q[0] - cx) > sx / 2 or abs(q[1] - cy) > sy / 2


def test_operators_move_a_box_that_would_cut_the_way():
    xyz = np.array([[1.0, 0.0, 0.3], [1.1, 0.0, 0.3], [3.0, 1.0, 0.3]])
    clusters = weight_clusters(xyz, np.array([5.0, 5.0, 1.0]))
    seen = []

    def feasible(boxes):  # stands in for the global planner: boxes near x = 1 cut the way
        seen.append(len(boxes))
        return all(b[0] > 2.0 for b in boxes)

    placed = 0
    for k in range(10):
        boxes = draw_boxes(
            clusters,
            np.random.default_rng([1, k]),
            standing_height=0.28,
            keep_clear=[],
            feasible=feasible,
        )
        assert all(b[0] > 2.0 for b in boxes)  # never one that cuts the way
        placed += len(boxes)
    assert seen and placed > 0


def test_bootstrap_interval_brackets_the_mean():
    x = np.random.default_rng(1).normal(10.0, 2.0, 40)
    ci = bootstrap_ci(x, seed=0)
    assert ci["lo"] < ci["mean"] < ci["hi"] and ci["hi"] - ci["lo"] < 3
    assert bootstrap_ci([4.0, 4.0, 4.0]) == {"n": 3, "mean": 4.0, "lo": 4.0, "hi": 4.0}
    assert bootstrap_ci([])["mean"] is None
