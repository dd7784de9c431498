"""Progress reads in a log: plain, rate-limited lines where the console is not a terminal, live bars where it is."""

from __future__ import annotations

import io

from rich.console import Console

from pivot_testbed.progress import LineProgress, LiveProgress, format_elapsed, show_progress


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def test_a_log_gets_a_line_at_the_start_every_interval_at_each_new_label_and_at_the_end() -> None:
    stream, clock = io.StringIO(), FakeClock()
    shown = LineProgress(Console(file=stream, width=200), interval_s=5.0, clock=clock)
    shown.update("frames", 0, 40, "rendering orbit")
    for done in range(1, 21):  # 20 frames over 10 s: a line at 5 s and at 10 s, none in between
        clock.now_s += 0.5
        shown.update("frames", done, 40)
    clock.now_s += 0.5
    shown.update("frames", 21, 40, "rendering traversal")  # a new label prints at once
    clock.now_s += 0.5
    shown.update("frames", 40, 40)  # the end prints at once
    shown.update("frames", 40, 40)  # ... once
    assert stream.getvalue().splitlines() == [
        "rendering orbit: 0/40, 0:00:00 elapsed",
        "rendering orbit: 10/40, 0:00:05 elapsed",
        "rendering orbit: 20/40, 0:00:10 elapsed",
        "rendering traversal: 21/40, 0:00:10 elapsed",
        "rendering traversal: 40/40, 0:00:11 elapsed",
    ]


def test_tasks_are_limited_separately_and_messages_are_printed_as_they_are() -> None:
    stream, clock = io.StringIO(), FakeClock()
    shown = LineProgress(Console(file=stream, width=200), clock=clock)
    shown.update("stages", 0, 5, "stage frames")
    shown.update("images a", 1, 3)
    shown.update("images a", 2, 3)  # within the interval: no line
    shown.print("[not markup] BM1/x: 12 s")
    shown.update("stages", 1, 5, "stage measured")
    assert stream.getvalue().splitlines() == [
        "stage frames: 0/5, 0:00:00 elapsed",
        "images a: 1/3, 0:00:00 elapsed",
        "[not markup] BM1/x: 12 s",
        "stage measured: 1/5, 0:00:00 elapsed",
    ]


def test_show_progress_picks_lines_for_a_file_and_bars_for_a_terminal() -> None:
    log = io.StringIO()
    with show_progress(Console(file=log)) as shown:
        assert isinstance(shown, LineProgress)
        shown.update("runs", 3, 3)
    assert log.getvalue() == "runs: 3/3, 0:00:00 elapsed\n"
    terminal = io.StringIO()
    with show_progress(Console(file=terminal, force_terminal=True, width=100)) as shown:
        assert isinstance(shown, LiveProgress)
        shown.update("runs", 3, 3)
    assert "runs: 3/3" not in terminal.getvalue() and "3/3" in terminal.getvalue()


def test_elapsed_time_reads_as_hours_minutes_seconds() -> None:
    assert format_elapsed(0.4) == "0:00:00" and format_elapsed(3725.9) == "1:02:05"
