"""Progress bars for the long commands (threshold, map, envelope): tqdm on stderr.

A bar shows what is done, what is running (its postfix), the elapsed time and, given a total, the
rate and the time left. It is drawn only when stderr is a terminal: piped or redirected, nothing is
written, so logs and captured output stay as they were.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

__all__ = ["progress_bar", "advance", "write_line"]


class _Bar(tqdm):
    # The searches fork worker processes: no monitor thread in the parent (it only tunes
    # miniters for bars that stall, which these redraw on every update anyway).
    monitor_interval = 0


def progress_bar(desc: str, unit: str, total: int | None = None, initial: int = 0) -> tqdm:
    """A bar on stderr, disabled (silent) unless stderr is a terminal; cleared when closed."""
    return _Bar(
        desc=desc,
        unit=unit,
        total=total,
        initial=initial,
        file=sys.stderr,
        disable=not sys.stderr.isatty(),
        leave=False,
        dynamic_ncols=True,
    )


def advance(bar: tqdm, done: int, postfix: str = "", total: int | None = None) -> None:
    """Move ``bar`` to ``done`` (never back), set its postfix and total, and redraw it."""
    if total is not None:
        bar.total = total
    bar.set_postfix_str(postfix, refresh=False)
    if done > bar.n:
        bar.update(done - bar.n)
    bar.refresh()


def write_line(line: str) -> None:
    """Print ``line`` to stdout (flushed) without tearing a bar drawn on the same terminal."""
    tqdm.write(line, file=sys.stdout)
    sys.stdout.flush()
