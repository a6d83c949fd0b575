"""A small run of the simulated-video experiments produces sane, correctly shaped output."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

pytest.importorskip("cv2")


def test_match_episodes_pairs_grasps_with_observations() -> None:
    from parc.bench.video import match_episodes
    from parc.perception.types import Observation
    from parc.sim.script import Episode

    eps = [
        Episode(0, "grasp", "Hold(a)", "Hold(a)", "Hold(a)", "a", 0, 10, 30, 40),
        Episode(1, "missed_hidden", "Hold(b)", "Hold(b)", None, "b", 50, 60, 80, 90),
        Episode(2, "wrong_grasp", "Hold(c)", "Hold(d)", "Hold(d)", "d", 100, 110, 130, 140),
    ]
    obs = [Observation("Hold(a)", 0, 1, 1.0, 112, 128), Observation("Hold(x)", 0, 1, 1.0, 300, 310)]
    # episodes start at frame 100 of the stream
    pairs = match_episodes(eps, 100, obs)
    assert pairs == [("Hold(a)", "Hold(a)"), ("Hold(d)", "missed"), ("(none)", "Hold(x)")]


@pytest.mark.slow
def test_exp1_small_run(tmp_path: Path) -> None:
    from parc.bench.video import run_exp1

    fig = run_exp1(out=tmp_path, n=1, conditions=("static",), progress=False, speed=2.5)
    st = fig["conditions"]["static"]
    assert st["sequences"] == 1 and 0.0 <= st["goal_accuracy"] <= 1.0 and st["grasps"] >= 3
    for name in ("activity_confusion_static.csv", "plan_confusion_static.csv", "sequences.csv", "summary.md"):
        assert (tmp_path / name).is_file()
    rows = list(csv.reader((tmp_path / "activity_confusion_static.csv").read_text().splitlines()))
    assert rows[0][-1] == "missed" and rows[-1][0] == "(none)"
    assert sum(int(x) for r in rows[1:-1] for x in r[1:]) == st["grasps"]
    goals = list(csv.reader((tmp_path / "plan_confusion_static.csv").read_text().splitlines()))
    assert [r[0] for r in goals[1:]] == ["TeaMaking", "ChocoMaking", "CoffeeMaking"]
    assert sum(int(x) for r in goals[1:] for x in r[1:]) == 1
    assert "usable of" in fig["summary"] and "CPUs" in fig["summary"]  # the machine line keeps the CPU counts


@pytest.mark.slow
def test_exp2_small_run(tmp_path: Path) -> None:
    from parc.bench.video import run_exp2

    fig = run_exp2(out=tmp_path, n=1, progress=False, speed=2.5, particles=200)
    rows = fig["rows"]
    assert len(rows) == 11 and rows[0]["completion"] == 0 and rows[-1]["completion"] == 1
    assert rows[0]["parc_mean_rank"] == pytest.approx(rows[0]["alone_mean_rank"])  # both start from the prior
    for r in rows:
        assert 1.0 <= r["parc_mean_rank"] <= 5.0 and 0.0 <= r["parc_top1"] <= 1.0
    assert (tmp_path / "fig7_video.csv").is_file() and (tmp_path / "summary.md").is_file()
