"""mkdocs hooks: the pages that describe the code are generated from it, so they cannot drift.

A page asks for a generated part with a marker comment on a line of its own:

- ``<!-- walker:scenario-fields -->``: every scenario field, from the dataclasses and the
  ``doc=`` strings of ``walker/scenario.py``;
- ``<!-- walker:cli -->``: every command's ``--help``, from the parser ``walker`` itself builds;
- ``<!-- walker:readme -->``: the README, its links made relative to ``docs/`` (the home page).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import types
import typing
from dataclasses import MISSING, fields, is_dataclass
from pathlib import Path

SCENARIO_MARKER = "<!-- walker:scenario-fields -->"
CLI_MARKER = "<!-- walker:cli -->"
README_MARKER = "<!-- walker:readme -->"
ROOT = Path(__file__).resolve().parents[1]


def _type_name(tp: object) -> str:
    """A field's annotation as a reader writes it: float, int, bool, str, or a tuple's shape."""
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_name(args[0])}"
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp) if a is not type(None))
    if is_dataclass(tp):
        return "table"
    return getattr(tp, "__name__", str(tp))


def _number(x: float) -> str:
    return f"{x:g}"


def _range(meta: dict) -> str:
    """What the scenario loader allows: choices, or the interval with its open ends."""
    if "choices" in meta:
        return ", ".join(f"`{c}`" for c in meta["choices"])
    lo, hi = meta.get("lo", -math.inf), meta.get("hi", math.inf)
    if lo == -math.inf and hi == math.inf:
        return ""
    left = "(" if meta.get("lo_open") or lo == -math.inf else "["
    right = ")" if hi == math.inf else "]"
    lo_s = "-inf" if lo == -math.inf else _number(lo)
    hi_s = "inf" if hi == math.inf else _number(hi)
    text = f"{left}{lo_s}, {hi_s}{right}"
    if "length" in meta:
        text += f", {meta['length']} values"
    return text


def _default(f) -> str:
    if f.default is not MISSING:
        value = f.default
    elif f.default_factory is not MISSING:  # type: ignore[misc]
        value = f.default_factory()  # type: ignore[misc]
    else:
        return ""
    if value is None:
        return "from the robot"
    if isinstance(value, bool):
        return "`true`" if value else "`false`"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, tuple):
        return "`[" + ", ".join(_number(v) for v in value) + "]`" if value else "`[]`"
    if isinstance(value, float | int):
        return f"`{_number(value)}`"
    return f"`{value}`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _section_table(cls: type) -> list[str]:
    hints = typing.get_type_hints(cls)
    rows = ["| field | type | default | allowed | meaning |", "|---|---|---|---|---|"]
    for f in fields(cls):
        rows.append(
            "| `{}` | {} | {} | {} | {} |".format(
                f.name,
                _type_name(hints[f.name]),
                _default(f),
                _range(dict(f.metadata)),
                _cell(f.metadata.get("doc", "")),
            )
        )
    return rows


def scenario_fields_markdown() -> str:
    """One table per section of a scenario file, in the order of ``Scenario``'s fields."""
    from walker.scenario import Scenario

    hints = typing.get_type_hints(Scenario)
    out: list[str] = []
    top = [f for f in fields(Scenario) if not is_dataclass(_element(hints[f.name]))]
    out += ["## Top level", "", "| field | type | meaning |", "|---|---|---|"]
    for f in top:
        out.append(f"| `{f.name}` | {_type_name(hints[f.name])} | {_top_level_doc(f.name)} |")
    for f in fields(Scenario):
        cls = _element(hints[f.name])
        if not is_dataclass(cls):
            continue
        many = typing.get_origin(hints[f.name]) is tuple
        heading = f"[[{f.name}]]" if many else f"[{f.name}]"
        out += ["", f"## `{heading}`", "", _cell((cls.__doc__ or "").strip().split("\n\n")[0])]
        if many:
            out += ["", f"A list: each `[[{f.name}]]` table is one entry."]
        out += [""] + _section_table(cls)
    return "\n".join(out) + "\n"


def _element(tp: object) -> object:
    """The dataclass a field holds, one or a tuple of them."""
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        return args[0] if args else tp
    return tp


def _top_level_doc(name: str) -> str:
    return {
        "name": "the scenario's name (default: the file's stem)",
        "description": "one line shown by `walker list`",
        "source": "where the experiment comes from (a figure of the paper, say)",
    }.get(name, "")


def cli_markdown() -> str:
    """Every command's ``--help``, as ``walker`` prints it at 100 columns."""
    os.environ["COLUMNS"] = "100"
    from walker import cli

    root = cli._build_parser()
    sub = next(a for a in root._actions if isinstance(a, argparse._SubParsersAction))
    out = ["## `walker`", "", "```text", root.format_help().rstrip(), "```"]
    for name in sub.choices:
        parser = cli._build_parser(name)
        action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        out += [
            "",
            f"## `walker {name}`",
            "",
            "```text",
            action.choices[name].format_help().rstrip(),
        ]
        out += ["```"]
    return "\n".join(out) + "\n"


def readme_markdown() -> str:
    """The README as the site's home page: ``docs/x.md`` links become ``x.md``."""
    text = (ROOT / "README.md").read_text()
    return re.sub(r"\]\(docs/", "](", text)


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001 (mkdocs' hook)
    if SCENARIO_MARKER in markdown:
        markdown = markdown.replace(SCENARIO_MARKER, scenario_fields_markdown())
    if CLI_MARKER in markdown:
        markdown = markdown.replace(CLI_MARKER, cli_markdown())
    if README_MARKER in markdown:
        markdown = markdown.replace(README_MARKER, readme_markdown())
    return markdown
