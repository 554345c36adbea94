"""A node's schema written out for readers: its ROS 2 params file and its table of parameters.

The shipped files under ``src/<pkg>/config/`` and ``docs/parameters.md`` are generated from the
schemas by ``scripts/params.py`` (``make params``), so a default or a description is written
once, in its ``Param``. ``params_file`` gives one ``/**`` section holding every parameter at its
default with a comment (description, allowed values, whether it may change while running);
dotted names become nested mappings, as ROS flattens them back; a parameter without a default
is written commented out. ``markdown_table`` gives the same facts as a table. Every value is
read back through YAML and must come out unchanged, so a file can never load differently from
the schema it was written from. No ROS import here.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from .params import Param, Schema

#: the column of the inline comments, and the longest line before a comment moves above its key
COMMENT_COLUMN = 33
LINE_LENGTH = 100
INDENT = "    "  # a parameter's indent under ``/**: ros__parameters:``
NBSP = "\u00a0"  # joins words that a wrapped comment must keep on one line

# characters that a plain (unquoted) scalar inside a flow list cannot hold
_FLOW_SPECIAL = set(",[]{}#&*!|>'\"%@`: ")
_WORD = re.compile(r"[A-Za-z0-9_]+")


@dataclass(frozen=True)
class Extra:
    """A key a params file sets that no schema holds (rclpy's own, e.g. ``use_sim_time``)."""

    name: str
    value: Any
    comment: str


# ---------------------------------------------------------------------------- values
def yaml_float(x: float) -> str:
    """The shortest text YAML 1.1 reads back as this float: ``0.04``, ``3.5e-4``, ``3.0e+6``.

    YAML 1.1 (PyYAML) reads ``1e-06`` as a string; its floats need a dot and a signed exponent.
    """
    if not math.isfinite(x):
        raise ValueError(f"{x!r}: a parameter file holds finite numbers only")
    a = abs(x)
    if a != 0.0 and (a >= 1e5 or a < 1e-3):
        for digits in range(17):
            text = f"{x:.{digits}e}"
            if float(text) == x:
                break
        mantissa, exponent = text.split("e")
        if "." not in mantissa:
            mantissa += ".0"
        return f"{mantissa}e{int(exponent):+d}"
    return repr(float(x))


def yaml_string(s: str, in_list: bool = False) -> str:
    """``s`` plain where YAML reads it back as this string, else double-quoted."""
    plain = (s != "" and s.strip() == s and not (in_list and _FLOW_SPECIAL & set(s))
             and "#" not in s and ": " not in s)
    if plain:
        try:
            plain = yaml.safe_load(s) == s
        except yaml.YAMLError:
            plain = False
    return s if plain else json.dumps(s)


def yaml_scalar(v: Any, in_list: bool = False) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return yaml_float(v)
    if isinstance(v, str):
        return yaml_string(v, in_list)
    raise TypeError(f"{v!r}: not a parameter value")


def file_value(p: Param, value: Any) -> Any:
    """What a params file holds for ``value`` of ``p``: a patterns list stays a list, an empty
    one is "" (a params file cannot hold an empty list)."""
    if p.kind == "patterns":
        return list(value) if value else ""
    return list(value) if isinstance(value, list | tuple) else value


def yaml_value(value: Any) -> str:
    if isinstance(value, list):
        items = [yaml_scalar(v, in_list=True) for v in value]
        if any(i.startswith('"') for i in items):  # one quoted string: all of them, to read alike
            items = [json.dumps(v) if isinstance(v, str) else i
                     for v, i in zip(value, items, strict=True)]
        return "[" + ", ".join(items) + "]"
    return yaml_scalar(value)


# ---------------------------------------------------------------------------- what it means
def _number(p: Param, x: float) -> str:
    return str(int(x)) if p.is_integer else f"{x:g}"


def allowed(p: Param, choices: bool = True) -> str:
    """The allowed values in words: ``> 0``, ``[0, 1]``, ``1..1023``, ``a | b``, ``6 entries``."""
    parts: list[str] = []
    if p.choices and choices:
        parts.append(" | ".join(p.choices))
    lo, hi = p.minimum, p.maximum
    if p.positive and hi is not None:
        parts.append(f"(0, {_number(p, hi)}]")
    elif p.positive:
        parts.append("> 0")
    elif lo is not None and hi is not None:
        parts.append(f"{_number(p, lo)}..{_number(p, hi)}" if p.is_integer
                     else f"[{_number(p, lo)}, {_number(p, hi)}]")
    elif lo is not None:
        parts.append(f">= {_number(p, lo)}")
    elif hi is not None:
        parts.append(f"<= {_number(p, hi)}")
    if parts and p.kind.endswith("_array"):
        parts[-1] = "each " + parts[-1]
    if p.size is not None:
        parts.append(f"{p.size} entries")
    return ", ".join(parts)


def _choices_said(p: Param) -> bool:
    """The description already names every choice (as a word of its own)."""
    words = set(_WORD.findall(p.description))
    return all(c in words for c in p.choices)


def meaning(p: Param) -> str:
    """The description with what it leaves out: the choices it does not name, the range, and
    whether the parameter may change while the node runs."""
    text = p.description.rstrip(".")
    if p.choices and not _choices_said(p):
        text += "; one of: " + " | ".join(p.choices)
    rng = allowed(p, choices=False)
    if rng:  # kept on one line when the comment is wrapped
        text += "; " + rng.replace(" ", NBSP)
    if p.dynamic:
        text += "; may change while running"
    return text


# ---------------------------------------------------------------------------- params file
def wrap(text: str, first: int, rest: int) -> list[str]:
    """Words of ``text`` in lines of at most ``first``, then ``rest`` characters."""
    lines: list[str] = []
    line = ""
    for word in text.split(" "):
        width = first if not lines else rest
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return [*lines, line] if line else lines


def _entry(indent: str, key: str, value: str | None, comment: str) -> list[str]:
    """``key: value  # comment``, the comment wrapped onto lines of its own at its column."""
    if value is None:  # no default: written commented out, to be filled in
        head = f"{indent}# {key}:"
    else:
        head = f"{indent}{key}: {value}"
    if not comment:
        return [head]
    start = max(len(head) + 1, COMMENT_COLUMN)
    chunks = wrap(comment, LINE_LENGTH - start - 2, LINE_LENGTH - COMMENT_COLUMN - 2)
    chunks = [c.replace(NBSP, " ") for c in chunks]
    return [f"{head.ljust(start - 1)} # {chunks[0]}",
            *(f"{' ' * COMMENT_COLUMN}# {c}" for c in chunks[1:])]


def _group(params: Sequence[Param]) -> list[tuple[str, list[Param] | Param]]:
    """Schema order, with consecutive names sharing a first dotted part grouped under it."""
    out: list[tuple[str, list[Param] | Param]] = []
    for p in params:
        head, dot, _ = p.name.partition(".")
        if dot:
            if out and out[-1][0] == head and isinstance(out[-1][1], list):
                out[-1][1].append(p)
            else:
                out.append((head, [p]))
        else:
            out.append((p.name, p))
    return out


def _param_lines(params: Sequence[Param], indent: str) -> list[str]:
    lines: list[str] = []
    for key, item in _group(params):
        if isinstance(item, list):
            unset = all(p.default is None for p in item)
            lines.append(f"{indent}# {key}:" if unset else f"{indent}{key}:")
            children = [Param(p.name.partition(".")[2], p.kind, p.default, p.description,
                              p.minimum, p.maximum, p.positive, p.choices, p.size, p.dynamic)
                        for p in item]
            lines += _param_lines(children, indent + "  ")
            continue
        p = item
        value = None if p.default is None else yaml_value(file_value(p, p.check(p.default)))
        lines += _entry(indent, key, value, meaning(p))
    return lines


def params_file(schema: Schema, header: str = "", extras: Iterable[Extra] = ()) -> str:
    """The text of a ROS 2 params file setting every parameter of ``schema`` to its default,
    for any namespace and under any node name (``/**``), with ``extras`` after them."""
    lines = [f"# {chunk}" for para in header.strip("\n").split("\n\n")
             for chunk in wrap(" ".join(para.split()), LINE_LENGTH - 2, LINE_LENGTH - 2)]
    lines += ["/**:  # any node name, any namespace (ccr-launch GRAPH namespace:=/NS)",
              "  ros__parameters:"]
    lines += _param_lines(list(schema), INDENT)
    for e in extras:
        lines += _entry(INDENT, e.name, yaml_value(e.value), e.comment)
    text = "\n".join(lines) + "\n"
    check_round_trip(schema, text, extras)
    return text


def check_round_trip(schema: Schema, text: str, extras: Iterable[Extra] = ()) -> None:
    """The written file gives each parameter exactly its default (and nothing else)."""
    from .params import flatten_parameters

    data = yaml.safe_load(text)
    given = flatten_parameters(data["/**"]["ros__parameters"])
    expected = {p.name: file_value(p, p.check(p.default)) for p in schema
                if p.default is not None}
    expected.update({e.name: e.value for e in extras})
    if given != expected:
        wrong = sorted(k for k in expected.keys() | given.keys()
                       if given.get(k, ...) != expected.get(k, ...))
        raise ValueError(f"{schema.node_name}: the written file does not read back as the "
                         f"schema's defaults: {wrong}")
    schema.validate({k: v for k, v in given.items() if k in schema})


# ---------------------------------------------------------------------------- table
def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_default(p: Param) -> str:
    if p.default is None:
        return "unset"
    return f"`{yaml_value(file_value(p, p.check(p.default)))}`"


def markdown_table(schema: Schema, extras: Iterable[Extra] = ()) -> str:
    """| parameter | default | allowed | meaning | for every parameter, in schema order."""
    rows = ["| parameter | default | allowed | meaning |", "|---|---|---|---|"]
    for p in schema:
        desc = p.description.rstrip(".")
        if p.dynamic:
            desc += " (may change while running)"
        rows.append(f"| `{p.name}` | {_cell(markdown_default(p))} | {_cell(allowed(p))} "
                    f"| {_cell(desc)} |")
    for e in extras:
        rows.append(f"| `{e.name}` | `{yaml_value(e.value)}` |  | {_cell(e.comment)} |")
    return "\n".join(rows) + "\n"
