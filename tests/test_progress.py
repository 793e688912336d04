"""Run progress: a bar redrawn in place on a terminal, throttled plain lines in a log; both name
the running step and show done / total, elapsed time and an estimate of the time left."""

from __future__ import annotations

import io
import time

from pipeline.engine.runner import CACHED, FAILED, RAN, Progress, clock_text

IDS = [("convert", "s1"), ("convert", "s2"), ("convert", "s3"), ("fit", "fold-1")]


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_clock_text() -> None:
    assert [clock_text(s) for s in (0, 65.4, 3725)] == ["0:00", "1:05", "1:02:05"]


def test_terminal_bar_is_one_line_redrawn_in_place() -> None:
    stream, clock = Terminal(), Clock()
    progress = Progress(IDS, stream, clock=clock, width=200)
    progress.start(("convert", "s1"))
    assert stream.getvalue().startswith("\r[" + "-" * Progress.BAR_WIDTH + "]  0/4 steps")
    assert "running convert s1" in stream.getvalue() and "\n" not in stream.getvalue()
    clock.now += 2.0
    progress.update(("convert", "s1"), RAN, 2.0)
    clock.now += 0.5
    progress.start(("convert", "s2"))
    last = stream.getvalue().split("\r")[-1]
    # 2 s of work per convert so far (and per step, none other known): 2 converts and 1 fit left,
    # 6 s of work at 2.5 s of wall time per 2 s of work
    assert last.startswith("[#####---------------]  1/4 steps, 0 cached, 0 failed  0:02 elapsed, about 0:08 left")
    assert last.endswith("running convert s2\x1b[K")
    for iid, status in zip(IDS[1:], (CACHED, FAILED, RAN)):
        clock.now += 1.0
        progress.update(iid, status, 1.0)
    assert stream.getvalue().endswith("\r4/4 steps in 0:06: 2 ran, 1 cached, 1 failed\x1b[K\n")
    assert stream.getvalue().count("\n") == 1


def test_terminal_line_is_cut_to_the_width() -> None:
    stream = Terminal()
    Progress(IDS, stream, clock=Clock(), width=30).start(("convert", "s1"))
    assert stream.getvalue() == "\r" + "[" + "-" * 20 + "]  0/4 s" + "\x1b[K"


def test_plain_lines_at_most_every_interval_and_when_a_step_finishes() -> None:
    stream, clock = io.StringIO(), Clock()
    progress = Progress(IDS, stream, interval_s=5.0, clock=clock)
    progress.start(("convert", "s1"))
    for iid in IDS[:2]:
        clock.now += 1.0
        progress.update(iid, RAN, 1.0)  # within 5 s of the first line: not shown
    clock.now += 1.0
    progress.start(("convert", "s3"))  # likewise
    clock.now += 4.0
    progress.show()  # the ticker, 7 s after the first line: shown
    clock.now += 1.0
    progress.update(("convert", "s3"), RAN, 5.0)  # convert finished: shown at once
    progress.update(("fit", "fold-1"), CACHED)
    assert "\r" not in stream.getvalue()
    assert stream.getvalue().splitlines() == [
        "0/4 steps, 0 cached, 0 failed; running convert s1; 0:00 elapsed",
        "2/4 steps, 0 cached, 0 failed; running convert s3; 0:07 elapsed, about 0:04 left",  # (2 - 1) s x 7/2
        "3/4 steps, 0 cached, 0 failed; convert done; 0:08 elapsed, about 0:03 left",  # 7/3 s x 8/7
        "4/4 steps in 0:08: 3 ran, 1 cached, 0 failed",
    ]


def test_the_ticker_keeps_a_log_current_while_a_task_runs() -> None:
    stream = io.StringIO()
    with Progress(IDS, stream, interval_s=0.05) as progress:
        progress.start(("fit", "fold-1"))
        time.sleep(0.3)
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 3 and all("running fit fold-1" in line for line in lines)


def test_quiet_writes_nothing() -> None:
    with Progress(IDS, None) as progress:
        progress.start(("convert", "s1"))
        progress.update(("convert", "s1"), RAN, 1.0)
    assert progress.ticker is None and progress.done == 1
