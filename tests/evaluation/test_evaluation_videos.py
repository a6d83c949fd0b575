"""Labelled videos: the label reader (formats, file:line errors) and the hold metrics against figures computed
by hand on tiny synthetic label sets (no video, no model: parc.evaluation.video_labels / video_scoring)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from parc.cli import main
from parc.errors import TraceError
from parc.evaluation.video_labels import load_video_labels
from parc.evaluation.video_scoring import (
    MISSED,
    NONE,
    Segment,
    edit_score,
    f1,
    f1_counts,
    iou,
    observed_segment,
    score_video,
    total,
    true_segment,
)
from parc.recognition.belief import GoalBelief


def tru(a: float, b: float, obj: str) -> Segment:
    return true_segment(a, b, obj, None)


def obs(a: float, b: float, sym: str) -> Segment:
    return observed_segment(a, b, sym)


# A small case worked by hand. Truth: A = cup [0, 4], B = cup [6, 8], C = bottle [10, 12].
# Observed (sorted by start): p1 = Hold(cup) [1, 4], p4 = Hold(cup) [2, 3], p2 = Hold(cup) [6.5, 9.5],
# p3 = Hold(cup) [10, 11].
#   IoU(A, p1) = 3/4 = .75; IoU(A, p4) = 1/4 = .25; IoU(B, p2) = 1.5/3.5 = .4286; IoU(C, p3) = 1/2 = .5.
# Same object (Lea et al.'s rule: the best same-label true segment, a hit only if it is still unmatched):
#   τ = .10 and .25: p1 → A (tp), p4 → A again (best IoU is A, already matched: fp), p2 → B (tp), p3: no cup
#   overlaps (fp); C missed. tp 2, fp 2, fn 1: P = .5, R = 2/3, F1 = 2·2/(2·2+2+1) = 4/7.
#   τ = .50: p2 (.4286) is now a fp and B a miss: tp 1, fp 3, fn 2, F1 = 2/7.
# Any object, τ = .10: p1 → A, p4 fp, p2 → B, p3 → C: tp 3, fp 1, fn 0, F1 = 6/7.
# Delays over the any-object pairs (A, p1), (B, p2), (C, p3): onsets +1, +.5, 0 → median .5; offsets 0, +1.5, -1
#   → median 0. Right object in 2 of the 3 pairs. Confusion: cup→Hold(cup) ×2, bottle→Hold(cup), (none)→Hold(cup).
# Edit score: true labels [cup, cup, bottle]; every observation is a cup, so it reads [cup, cup, cup, cup];
#   Levenshtein = 1 substitution + 1 insertion = 2; 100 · (1 − 2/4) = 50.
TRUTH = [tru(0, 4, "cup"), tru(6, 8, "cup"), tru(10, 12, "bottle")]
OBSERVED = [obs(1, 4, "Hold(cup)"), obs(6.5, 9.5, "Hold(cup)"), obs(10, 11, "Hold(cup)"), obs(2, 3, "Hold(cup)")]


def test_iou_by_hand() -> None:
    assert iou(tru(0, 2, "cup"), obs(0.5, 2.5, "Hold(cup)")) == pytest.approx(1.5 / 2.5)
    assert iou(tru(0, 1, "cup"), obs(1, 2, "Hold(cup)")) == 0.0  # touching is no overlap
    assert iou(tru(0, 4, "cup"), obs(1, 2, "Hold(cup)")) == pytest.approx(0.25)


def test_f1_at_thresholds_by_hand() -> None:
    obs = sorted(OBSERVED, key=lambda s: s.start_s)
    assert f1_counts(TRUTH, obs, 0.1) == (2, 2, 1)
    assert f1_counts(TRUTH, obs, 0.25) == (2, 2, 1)
    assert f1_counts(TRUTH, obs, 0.5) == (1, 3, 2)
    p, r, f = f1(2, 2, 1)
    assert (p, r, f) == (pytest.approx(0.5), pytest.approx(2 / 3), pytest.approx(4 / 7))
    assert f1(1, 3, 2)[2] == pytest.approx(2 / 7)


def test_score_video_by_hand() -> None:
    s = score_video("v", TRUTH, OBSERVED, 12.0)
    assert s.counts[0.1] == (2, 2, 1) and s.counts[0.5] == (1, 3, 2)
    assert s.counts_any[0.1] == (3, 1, 0)
    assert s.prf(0.1, any_object=True)[2] == pytest.approx(6 / 7)
    assert sorted(s.onset_s) == pytest.approx([0.0, 0.5, 1.0])
    assert sorted(s.offset_s) == pytest.approx([-1.0, 0.0, 1.5])
    d = s.to_dict()
    assert d["onset_delay_s"] == 0.5 and d["offset_delay_s"] == 0.0
    assert s.object_accuracy == pytest.approx(2 / 3)
    assert sorted(s.confusion) == sorted(
        [("cup", "Hold(cup)"), ("cup", "Hold(cup)"), ("bottle", "Hold(cup)"), (NONE, "Hold(cup)")]
    )
    assert s.edit == pytest.approx(50.0)
    assert not s.hold_free and math.isnan(s.false_holds_per_min)


def test_misses_enter_the_confusion() -> None:
    s = score_video("v", [tru(0, 1, "cup"), tru(5, 6, "knife")], [obs(0, 1, "Hold(cup)")], 6.0)
    assert sorted(s.confusion) == [("cup", "Hold(cup)"), ("knife", MISSED)]
    assert s.counts[0.5] == (1, 0, 1)


def test_edit_score_by_hand() -> None:
    assert edit_score([], []) == 100.0
    assert edit_score([], ["Hold(cup)", "Hold(cup)"]) == 0.0
    assert edit_score(["a", "b", "c"], ["a", "c"]) == pytest.approx(100 * (1 - 1 / 3))  # one deletion


def test_false_holds_per_minute_by_hand() -> None:
    # 2 holds observed in a 30 s hold-free video: 4 per minute; with a 90 s hold-free video without any and a
    # video with holds (not counted): 2 holds in 2 minutes = 1 per minute
    a = score_video("a", [], [obs(1, 2, "Hold(cup)"), obs(10, 12, "Hold(bowl)")], 30.0)
    b = score_video("b", [], [], 90.0)
    c = score_video("c", [tru(0, 1, "cup")], [obs(0, 1, "Hold(cup)"), obs(3, 4, "Hold(cup)")], 60.0)
    assert a.hold_free and a.false_holds_per_min == pytest.approx(4.0)
    assert b.false_holds_per_min == 0.0 and b.edit == 100.0 and math.isnan(b.prf(0.5)[2])
    assert a.counts[0.1] == (0, 2, 0) and a.prf(0.1)[2] == 0.0  # F1 = 2·0 / (0 + 2 + 0)
    t = total([a, b, c])
    assert t.false_holds == 2 and t.false_holds_per_min == pytest.approx(1.0)
    # counts summed over the videos: tp 1 (c), fp 2 (a) + 1 (c), fn 0
    assert t.counts[0.5] == (1, 3, 0)
    assert t.prf(0.5)[2] == pytest.approx(2 / 5)
    assert t.edit == pytest.approx((0.0 + 100.0 + 50.0) / 3)
    assert t.videos == 3 and t.duration_s == 180.0


def test_object_matches_by_name_and_by_symbol() -> None:
    aliased = true_segment(0, 2, "cup", None, {"cup": "Hold(mug)"})  # the mapping turns cup into Hold(mug)
    assert f1_counts([aliased], [obs(0, 2, "Hold(mug)")], 0.5) == (1, 0, 0)  # by library symbol
    assert f1_counts([aliased], [obs(0, 2, "Hold(cup)")], 0.5) == (1, 0, 0)  # by object name
    assert f1_counts([aliased], [obs(0, 2, "Hold(bottle)")], 0.5) == (0, 1, 1)
    by_symbol = true_segment(0, 2, None, "Hold(cup)")
    assert f1_counts([by_symbol], [obs(0, 2, "Hold(cup)")], 0.5) == (1, 0, 0)


def test_goal_top1_at_the_end() -> None:
    b = GoalBelief(("MakeDrink", "SetTable"), (0.7, 0.3))
    assert score_video("v", [], [], 1.0, goal="MakeDrink", belief=b).goal_top1 == 1.0
    assert score_video("v", [], [], 1.0, goal="SetTable", belief=b).goal_top1 == 0.0
    tie = GoalBelief(("MakeDrink", "SetTable"), (0.5, 0.5))
    assert score_video("v", [], [], 1.0, goal="SetTable", belief=tie).goal_top1 == 0.5
    assert score_video("v", [], [], 1.0, belief=b).goal_top1 is None  # no goal label
    scores = [score_video("v", [], [], 1.0, goal=g, belief=b) for g in ("MakeDrink", "SetTable")]
    assert total(scores).goal_top1 == 0.5


# -- the label reader -------------------------------------------------------------------------------
def _write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_text(text, encoding="utf-8")
    return p


def test_reads_parc_json_yaml_csv_and_the_shared_form(tmp_path: Path) -> None:
    for v in ("a.mp4", "b.mp4"):
        (tmp_path / v).write_bytes(b"")
    js = _write(
        tmp_path,
        "l.json",
        json.dumps(
            {
                "library": "kitchen-coco",
                "videos": [
                    {"video": "a.mp4", "goal": "MakeDrink", "holds": [{"start_s": 3.2, "end_s": 5, "object": "cup"}]},
                    {"video": "b.mp4", "holds": []},
                ],
            }
        ),
    )
    yml = _write(
        tmp_path,
        "l.yaml",
        "videos:\n  a.mp4:\n    goal: MakeDrink\n    holds:\n      - {start_s: 3.2, end_s: 5, symbol: Hold(cup)}\n  b.mp4: {}\n",
    )
    csv_ = _write(tmp_path, "l.csv", "video,start_s,end_s,object,goal\na.mp4,3.2,5,cup,MakeDrink\nb.mp4,,,,\n")
    shared = _write(
        tmp_path,
        "gt.json",
        '{"_format": "x", "a.mp4": {"kind": "holds", "hands": 2, "holds": [{"start_s": 3.2, "end_s": 5.0, '
        '"object": "cup"}], "visible_not_held": [], "note": "n"}, "b.mp4": {"kind": "no_hold", "holds": []}}',
    )
    for p in (js, yml, csv_, shared):
        labels = load_video_labels(p)
        assert [v.name for v in labels.videos] == ["a.mp4", "b.mp4"], p
        a, b = labels.videos
        assert a.path == tmp_path / "a.mp4" and b.holds == ()
        assert (a.holds[0].start_s, a.holds[0].end_s, a.holds[0].label) == (
            3.2,
            5.0,
            "Hold(cup)" if p == yml else "cup",
        )
    assert load_video_labels(js).library == "kitchen-coco"
    assert load_video_labels(csv_).videos[0].goal == "MakeDrink"
    assert load_video_labels(shared).videos[1].kind == "no_hold"


def test_a_bare_list_of_entries_is_read(tmp_path: Path) -> None:
    p = _write(
        tmp_path, "b.yaml", "- video: x.mp4\n  holds:\n    - {start_s: 0, end_s: 1.5, object: cup}\n- {video: y.mp4}\n"
    )
    labels = load_video_labels(p, check_files=False)
    assert [(v.name, len(v.holds)) for v in labels.videos] == [("x.mp4", 1), ("y.mp4", 0)]
    assert labels.videos[0].holds[0].where == f"{p}:3"


def test_json_indented_with_tabs_is_read(tmp_path: Path) -> None:
    p = _write(tmp_path, "t.json", '{\n\t"videos": [\n\t\t{"video": "x.mp4", "holds": []}\n\t]\n}\n')
    assert load_video_labels(p, check_files=False).videos[0].name == "x.mp4"


@pytest.mark.parametrize(
    ("name", "text", "expected"),
    [
        (
            "e.json",
            '{"videos": [\n {"video": "a.mp4", "holds": [\n  {"start_s": 2, "end_s": 1, "object": "cup"}]}]}',
            "e.json:3: videos[0].holds[0].end_s: expected end_s > start_s, found 2 .. 1",
        ),
        ("u.json", '{"videos": [\n {"video": "a.mp4",\n  "hold": []}]}', "u.json:3: videos[0].hold: unknown field"),
        (
            "m.json",
            '{"videos": [{"video": "a.mp4", "holds": [\n {"start_s": 1, "end_s": 2}]}]}',
            "m.json:2: videos[0].holds[0]: expected an 'object'",
        ),
        (
            "n.json",
            '{"videos": [{"video": "a.mp4", "holds": [{"start_s": "x", "end_s": 2, "object": "c"}]}]}',
            "n.json:1: videos[0].holds[0].start_s: expected a finite number of seconds, found 'x'",
        ),
        ("s.json", '{"videos": [\n', "s.json:2"),
        ("h.csv", "clip,from,to\n", "h.csv:1: expected a header row naming the columns video, start_s, end_s"),
        (
            "b.csv",
            "video,start_s,end_s,object\na.mp4,1,2,cup\na.mp4,one,2,cup\n",
            "b.csv:3: start_s: expected a number",
        ),
        (
            "g.csv",
            "video,start_s,end_s,object,goal\na.mp4,1,2,cup,MakeDrink\na.mp4,3,4,cup,SetTable\n",
            "g.csv:3: video 'a.mp4' has goal 'SetTable', but 'MakeDrink' at g.csv:2",
        ),
        ("r.csv", "video,start_s,end_s,object\na.mp4,2,2,cup\n", "r.csv:2: end_s: expected end_s > start_s"),
        (
            "d.json",
            '{"videos": [{"video": "a.mp4"},\n {"video": "a.mp4"}]}',
            "d.json:2: video 'a.mp4' is labelled twice",
        ),
        ("z.json", '{"videos": []}', "no video is labelled"),
    ],
)
def test_label_errors_name_file_and_line(tmp_path: Path, name: str, text: str, expected: str) -> None:
    p = _write(tmp_path, name, text)
    with pytest.raises(TraceError) as ei:
        load_video_labels(p, check_files=False)
    assert str(ei.value).startswith(str(p))
    assert expected in str(ei.value).replace(str(tmp_path) + "/", "")


def test_missing_video_and_library_checks(tmp_path: Path) -> None:
    from parc.corpus import load_library

    p = _write(tmp_path, "l.json", '{"videos": [\n {"video": "nowhere.mp4", "holds": []}]}')
    with pytest.raises(TraceError, match=r"l\.json:2: video 'nowhere.mp4' not found"):
        load_video_labels(p)
    (tmp_path / "a.mp4").write_bytes(b"")
    lib = load_library("kitchen-coco")
    g = _write(tmp_path, "g.json", '{"videos": [\n {"video": "a.mp4", "goal": "Fly", "holds": []}]}')
    with pytest.raises(TraceError, match=r"g\.json:2: goal 'Fly' is not a goal of the plan library 'kitchen-coco'"):
        load_video_labels(g, library=lib)
    s = _write(
        tmp_path,
        "s.json",
        '{"videos": [{"video": "a.mp4", "holds": [\n {"start_s": 0, "end_s": 1, "symbol": "Hold(cat)"}]}]}',
    )
    with pytest.raises(TraceError, match=r"s\.json:2: symbol 'Hold\(cat\)' is not a terminal"):
        load_video_labels(s, library=lib)


def test_cli_bad_label_file_exits_2_with_file_and_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _write(
        tmp_path,
        "bad.json",
        '{"videos": [\n {"video": "a.mp4", "holds": [\n  {"start_s": 1, "end_s": -2, "object": "cup"}]}]}',
    )
    assert main(["eval", "--videos", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"parc: error: {p}:3: videos[0].holds[0].end_s: expected seconds from the first frame (>= 0)" in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_cli_videos_argument_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval"]) == 2
    assert "give LIB TRACES (labelled traces) or --videos LABELS" in capsys.readouterr().err
    p = _write(tmp_path, "l.json", '{"videos": [{"video": "a.mp4", "holds": []}]}')
    assert main(["eval", "kitchen-coco", "t.txt", "--videos", str(p)]) == 2
    assert "and --videos: give one" in capsys.readouterr().err
    assert main(["eval", "--videos", str(p), "--recognizer", "exact", "--recognizer", "auto"]) == 2
    assert "one --recognizer" in capsys.readouterr().err
    assert main(["eval", "--videos", str(p), "--train", "t.txt"]) == 2
    assert "--train and --smoothing apply to labelled traces" in capsys.readouterr().err
    assert main(["eval", "exp2", "t.txt", "--detector", "marker"]) == 2
    assert "--detector apply to labelled videos only" in capsys.readouterr().err
    assert main(["eval", "--videos", str(tmp_path / "none.json")]) == 2
    assert "none.json: cannot read video labels" in capsys.readouterr().err
