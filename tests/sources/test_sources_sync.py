"""Colour/depth pairing by nearest stamp (shared by the bag and ROS 2 sources)."""

from __future__ import annotations

from parc.sources.sync import NearestStampSync


def test_nearest_depth_within_tolerance_and_release_order() -> None:
    s: NearestStampSync[str, str] = NearestStampSync(10)
    s.add_color(100, "c100")
    s.add_color(200, "c200")
    for t in (85, 96, 103, 150):
        s.add_depth(t, f"d{t}")
    # 103 is nearest to 100 (gap 3 < 4); 200 waits until a depth later than 210 arrives
    assert list(s.ready()) == [(100, "c100", "d103")]
    assert s.pending == 1
    s.add_depth(215, "d215")
    assert list(s.ready()) == [(200, "c200", None)]  # nothing within 10 of 200


def test_colour_only_waits_for_the_next_colour_unless_told_not_to() -> None:
    held: NearestStampSync[str, str] = NearestStampSync(5, depth=False)
    held.add_color(1, "a")
    assert list(held.ready()) == []
    held.add_color(2, "b")
    assert list(held.ready()) == [(1, "a", None)]
    assert list(held.flush()) == [(2, "b", None)]
    live: NearestStampSync[str, str] = NearestStampSync(5, depth=False, hold_for_next_color=False)
    live.add_color(1, "a")
    live.add_depth(1, "ignored")
    assert list(live.ready()) == [(1, "a", None)]


def test_too_many_waiting_colour_items_are_released() -> None:
    s: NearestStampSync[int, int] = NearestStampSync(10, max_pending=2)
    for t in (0, 100, 200):
        s.add_color(t, t)
    assert [c for _, c, _ in s.ready()] == [0]
    assert s.pending == 2
