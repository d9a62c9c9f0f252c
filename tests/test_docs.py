"""The README and the docs pages are true: every command they show runs, and they say what is true
now.

Every fenced ``bash`` block of ``README.md`` and ``docs/*.md`` runs here as a shell script, in a
fresh directory that holds copies of ``scenarios/`` and ``models/`` (a clone's top level, as the
README's commands assume), and must exit 0. Every ``python`` block runs likewise. A line of a bash
block that installs, builds the docs, runs the suite, the benchmark or a Ray cluster is what
``.ci/run`` does: such a line must appear in ``.ci/run`` as it is written, and is not run here.
``walker view`` opens a window: it runs on a virtual X server (``xvfb-run``) with
``--quit-at-end``, which closes the window when the walk ends, as a user would.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from dataclasses import fields, is_dataclass
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
CI_SCRIPT = ROOT / ".ci" / "run"
# lines that CI runs in its own setting (a fresh venv, a Ray cluster), not a test
CI_PREFIXES = (
    "pip ",
    "python -m pip ",
    "python -m pytest",
    "mkdocs ",
    "python benchmarks/",
    "ray ",
)
STAMP_MARKER = "<!-- results-stamp -->"
DATE = re.compile(r"20[0-9]{2}-[0-9]{2}-[0-9]{2}")
FENCE = re.compile(r"^```(\w*)\s*$")


def _blocks(page: Path) -> list[tuple[str, int, str]]:
    """(language, first line, text) of every fenced block of ``page``."""
    out, lang, start, body = [], None, 0, []
    for number, line in enumerate(page.read_text().splitlines(), 1):
        m = FENCE.match(line.strip())
        if lang is None and m:
            lang, start, body = m.group(1), number + 1, []
        elif lang is not None and line.strip() == "```":
            out.append((lang, start, "\n".join(body)))
            lang = None
        elif lang is not None:
            body.append(line)
    return out


def _logical_lines(script: str) -> list[str]:
    """Shell lines with their backslash continuations joined, comments and blanks dropped."""
    joined = script.replace("\\\n", " ")
    return [
        ln.strip() for ln in joined.splitlines() if ln.strip() and not ln.strip().startswith("#")
    ]


def _cases(lang: str) -> list:
    cases = []
    for page in PAGES:
        for block_lang, line, text in _blocks(page):
            if block_lang == lang:
                name = f"{page.relative_to(ROOT)}:{line}"
                cases.append(pytest.param(text, id=name))
    return cases


def _workdir(tmp_path: Path) -> Path:
    """A directory that looks like a clone's top level, for the commands to run in."""
    for name in ("scenarios", "models"):
        shutil.copytree(ROOT / name, tmp_path / name)
    return tmp_path


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["MUJOCO_GL"] = "egl"
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    return env


def _runs_in_a_clone(argv: list[str], tmp_path: Path) -> None:
    """Run ``argv`` in a clone-like directory (``_workdir``) and require exit 0."""
    proc = subprocess.run(
        argv, cwd=_workdir(tmp_path), env=_env(), capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, (
        f"exit {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )


def test_the_pages_have_commands() -> None:
    """The harness sees the README's blocks (a parser that finds nothing would pass vacuously)."""
    readme = [b for b in _blocks(ROOT / "README.md") if b[0] == "bash"]
    assert len(readme) >= 6
    assert any("walker threshold" in text for _, _, text in readme)


@pytest.mark.slow
@pytest.mark.parametrize("script", _cases("bash"))
def test_bash_block_runs(script: str, tmp_path: Path) -> None:
    ci = CI_SCRIPT.read_text()
    run = []
    for line in _logical_lines(script):
        if line.startswith(CI_PREFIXES):
            assert line in ci, f"{line!r} is neither run here nor in .ci/run"
        elif line.startswith("walker view"):
            if shutil.which("xvfb-run") is None and not os.environ.get("CI"):
                pytest.skip("walker view needs an X server: install xvfb (CI does)")
            run.append(f"xvfb-run -a -s '-screen 0 1280x720x24' {line} --quit-at-end")
        elif not line.startswith("export "):  # the environment is set by _env
            run.append(line)
    if not run:
        return
    _runs_in_a_clone(["bash", "-euo", "pipefail", "-c", "\n".join(run)], tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("code", _cases("python"))
def test_python_block_runs(code: str, tmp_path: Path) -> None:
    _runs_in_a_clone([sys.executable, "-c", code], tmp_path)


def test_readme_is_a_short_guide() -> None:
    """At most 300 lines, and its first 100 get a newcomer through install, run, push, threshold,
    video and a changed gait."""
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 300
    head = "\n".join(lines[:100])
    for needle in (
        "pip install",
        "walker run",
        "pushes=",
        "walker threshold",
        "--video",
        "--set gait.",
    ):
        assert needle in head, needle


def test_no_dates_but_the_results_stamp() -> None:
    """The README and the docs say what is true now; dated history is in CHANGELOG.md."""
    for page in PAGES:
        lines = page.read_text().splitlines()
        for i, line in enumerate(lines):
            stamped = i > 0 and lines[i - 1].strip() == STAMP_MARKER
            if page.name == "README.md" and stamped:
                continue
            assert not DATE.search(line), f"{page.relative_to(ROOT)}:{i + 1}: {line}"


def test_links_stay_inside_the_repository() -> None:
    for page in PAGES:
        text = page.read_text()
        assert "../shared" not in text, page
        for target in re.findall(r"\]\(([^)#\s]+)", text):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            assert (page.parent / target).resolve().exists(), f"{page.name}: {target}"


def test_every_scenario_field_is_documented() -> None:
    """docs/scenario-reference.md is generated from the ``doc=`` strings: none may be missing."""
    from walker.scenario import Scenario

    sys.path.insert(0, str(ROOT / "docs"))
    try:
        import hooks
    finally:
        sys.path.pop(0)
    import typing

    hints = typing.get_type_hints(Scenario)
    for f in fields(Scenario):
        cls = hooks._element(hints[f.name])
        if is_dataclass(cls):
            for sub in fields(cls):
                assert sub.metadata.get("doc"), f"{f.name}.{sub.name} has no doc="
    text = hooks.scenario_fields_markdown()
    assert "`step_duration`" in text and "`[step_adjustment]`" in text
    assert "## `walker threshold`" in hooks.cli_markdown()


def _table_names(page: str, after: str = "") -> set[str]:
    """Every name in backticks in the first column of the page's tables (after a heading)."""
    text = (ROOT / "docs" / page).read_text()
    text = text[text.index(after) :] if after else text
    names: set[str] = set()
    for row in re.findall(r"^\| ([^|]+)\|", text, flags=re.M):
        names |= set(re.findall(r"`([a-z_0-9]+)`", row))
    return names


@pytest.mark.slow
def test_outputs_page_lists_every_output() -> None:
    """docs/outputs.md names every array of log.npz and every top-level key of summary.json, of a
    full-body run and of one with step timing (which adds arrays); its log.npz section names
    nothing else."""
    import walker

    plain = walker.run(walker.load_scenario("ten_steps", ["gait.steps=2"]), backend="mujoco")
    timed = walker.run(
        walker.load_scenario(
            "step_adjust_push_120", ["gait.steps=4", "step_adjustment.timing=true"]
        ),
        backend="lipm",
    )
    names = _table_names("outputs.md")
    logs = set(plain.log) | set(timed.log)
    keys = set(plain.summary) | set(timed.summary)
    assert logs <= names, sorted(logs - names)
    assert keys <= names, sorted(keys - names)
    log_section = _table_names("outputs.md", after="## `log.npz`")
    assert log_section <= logs, sorted(log_section - logs)
    json.dumps(plain.summary)  # JSON-ready, as written
    assert isinstance(plain.log["time"], np.ndarray)
