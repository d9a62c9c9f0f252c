"""Progress bars (tqdm on stderr): drawn on a terminal with what is done and running, silent when piped."""

from __future__ import annotations

import io
import json
import sys

from walker.envelope_cli import _gait_label
from walker.map_cli import _show_map
from walker.progress import advance, progress_bar, write_line
from walker.push import map as push_map
from walker.push.map import MapProgress, compute_map
from walker.push.search import SearchProgress
from walker.threshold_cli import _show_search


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _on_a_terminal(monkeypatch) -> _Terminal:
    """stderr as a terminal. Set in the test itself: pytest re-installs its own capture of
    sys.stderr between a fixture's setup and the test."""
    err = _Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    return err


def test_a_search_on_a_terminal_shows_its_rounds_its_bracket_and_a_total_once_bracketed(
    monkeypatch,
):
    terminal = _on_a_terminal(monkeypatch)
    with progress_bar("threshold", unit="round") as bar:
        show = _show_search(bar)
        show(SearchProgress(sims=3, rounds=3, rounds_left=None, survived_n=400.0, fell_n=None))
        assert "bracketing, 3 sims" in terminal.getvalue()
        show(SearchProgress(sims=9, rounds=5, rounds_left=2, survived_n=800.0, fell_n=850.0))
        last = terminal.getvalue().split("\r")[-1]
        assert "threshold" in last and "5/7" in last and "[800, 850] N, 9 sims" in last
        assert "<" in last  # elapsed < time left, tqdm's ETA


def test_a_map_on_a_terminal_counts_resumed_cells_and_names_the_running_one(monkeypatch):
    terminal = _on_a_terminal(monkeypatch)
    with progress_bar("map", unit="cell") as bar:
        show = _show_map(bar)
        show(MapProgress(done=4, total=12, current="lqg 45 deg t = 2.5 s"))
        last = terminal.getvalue().split("\r")[-1]
        assert "4/12" in last and "lqg 45 deg t = 2.5 s" in last
        show(MapProgress(done=5, total=12, current="lqg 90 deg t = 2.5 s"))
        assert "5/12" in terminal.getvalue().split("\r")[-1]


def test_piped_stderr_gets_no_bar_and_lines_reach_stdout_unchanged(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stderr", io.StringIO())  # not a terminal
    with progress_bar("envelope", unit="gait", total=2) as bar:
        advance(bar, 0, _gait_label("sample", 0))
        write_line("sample   0  a gait's line")
        advance(bar, 1, _gait_label("sample", 1))
    assert sys.stderr.getvalue() == ""
    assert capsys.readouterr().out == "sample   0  a gait's line\n"


def test_compute_map_reports_every_cell_resumed_ones_included_and_none_running_at_the_end(
    tmp_path, monkeypatch
):
    def cell(name, overrides, ablation, time, direction, duration, backend, resolution, *search):
        force = 100.0 + direction
        return {"ablation": ablation, "push_time_s": time, "direction_deg": direction,
                "max_force_n": force, "bound_force_n": 940.0}  # fmt: skip

    monkeypatch.setattr(push_map, "_cell", cell)
    settings = dict(directions=2, phases=1, backend="lipm", resolution=50.0)
    seen: list[MapProgress] = []
    compute_map("ten_steps", tmp_path, **settings, progress=seen.append)
    cells = 2 * len(push_map.ABLATIONS)  # two directions, one phase
    assert [p.done for p in seen] == list(range(cells + 1)) and {p.total for p in seen} == {cells}
    assert seen[0].current == "feed_forward 0 deg t = 2.5 s"
    assert seen[-1].current is None
    # Resumed: the cells already in map.json count as done from the first report on.
    data = json.loads((tmp_path / "map.json").read_text())
    assert data["failed"] == [] and len(data["cells"]) == cells
    (tmp_path / "map.json").write_text(json.dumps({**data, "cells": data["cells"][:4]}))
    seen.clear()
    compute_map("ten_steps", tmp_path, **settings, progress=seen.append)
    assert [p.done for p in seen] == list(range(4, cells + 1))
    assert seen[0].current == "lqg_step 0 deg t = 2.5 s"
