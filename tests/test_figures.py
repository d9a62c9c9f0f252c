"""`walker figures`: every paper figure from the bundled scenarios, and an index that names them."""

import re

import pytest

import walker.figures
from walker.cli import main
from walker.errors import BackendUnavailableError

PAPER_FIGURES = ("Fig. 4", "Fig. 6", "Fig. 7", "Fig. 8", "Fig. 9", "Fig. 11")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _mujoco_unavailable(real):
    def make_backend(name, scenario):
        if name == "mujoco":
            raise BackendUnavailableError("backend 'mujoco' is not available (test stand-in)")
        return real(name, scenario)

    return make_backend


@pytest.mark.slow
def test_walker_figures_writes_every_figure_and_names_an_unavailable_backend(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.setattr(
        walker.figures, "make_backend", _mujoco_unavailable(walker.figures.make_backend)
    )
    out = tmp_path / "figs"
    assert main(["figures", "--out", str(out), "--backends", "lipm,mujoco"]) == 0
    index = (out / "README.md").read_text()
    files = re.findall(r"\| (Fig\. \d+) \| \[([\w.]+\.png)\]", index)
    assert tuple(paper for paper, _ in files) == PAPER_FIGURES
    for _paper, name in files:
        data = (out / name).read_bytes()
        assert data[:8] == PNG_SIGNATURE and len(data) > 20_000, name
    assert "**mujoco** was requested but is unavailable" in index
    assert "test stand-in" in index
    assert "| lipm |" in index and "lipm, mujoco" not in index  # nothing drawn for mujoco
    assert "not drawn" in capsys.readouterr().out


def test_walker_figures_exits_2_when_no_requested_backend_can_run(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(
        walker.figures, "make_backend", _mujoco_unavailable(walker.figures.make_backend)
    )
    assert main(["figures", "--out", str(tmp_path), "--backend", "mujoco"]) == 2
    assert "test stand-in" in capsys.readouterr().err
    assert not (tmp_path / "README.md").exists()


def test_walker_figures_rejects_an_unknown_backend_by_name(tmp_path, capsys):
    assert main(["figures", "--out", str(tmp_path), "--backends", "lipm,bullet"]) == 2
    assert "'bullet'" in capsys.readouterr().err
