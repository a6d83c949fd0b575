"""The live terminal view fits the terminal: no line wider than it, so the in-place redraw leaves no garbage."""

from __future__ import annotations

import io
import re

import numpy as np
import pytest

from parc.events import FrameResult
from parc.frames import Frame
from parc.perception.types import Detections, Observation
from parc.recognition.belief import GoalBelief
from parc.sinks.terminal import LiveView, fit

ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def _result(i: int) -> FrameResult:
    f = Frame(np.zeros((8, 8, 3), np.uint8), index=i, ground_truth={"goal": "TeaMaking", "performed": "x"})
    goals = ("TeaMaking", "ChocoMaking", "CoffeeMaking-with-a-very-long-name")
    nxt = (("Hold(waterpitcher)", 0.4), ("Hold(coffeemaker)", 0.3), ("Hold(chocolate)", 0.2))
    b = GoalBelief(goals, (0.5, 0.3, 0.2), nxt, n_observations=1)
    return FrameResult(f, Detections.empty(()), (), Observation("Hold(waterpitcher)", 0, 1, 0.9), b)


@pytest.mark.parametrize("width", [20, 40, 60, 80, 200])
def test_every_line_fits_the_width(width: int) -> None:
    out = _Tty()
    view = LiveView(stream=out, live=True, total=100, width=width, every_s=0.0)
    view.sequence_label = "execution 1/3 (TeaMaking, subject-1)"
    for i in range(3):
        view.update(_result(i), force=True)
    lines = view.lines(_result(3), 12.5)
    assert len(lines) == 6
    for line in lines:
        assert len(ANSI.sub("", line)) <= width - 1, line
    # the redraw moves up exactly the lines it drew before: no line wraps, so nothing is left over
    drawn = ANSI.sub("", out.getvalue()).split("\n")
    assert all(len(x) <= width - 1 for x in drawn)
    assert out.getvalue().count("\x1b[6F") == 2


def test_fit_keeps_colours_and_marks_the_cut() -> None:
    assert fit("\x1b[1mPARC\x1b[0m frame 12", 8) == "\x1b[1mPARC\x1b[0m fr…\x1b[0m"
    assert fit("short", 10) == "short"
