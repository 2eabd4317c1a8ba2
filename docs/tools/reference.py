"""MkDocs hook: the reference pages that the code writes, so that they cannot drift from it.

A page holds a marker comment where a generated part goes:

``<!-- generated: cli -->``
    every command of ``sagabot`` with its usage and options, from the argparse parser
    (``sagabot.cli.build_parser``);
``<!-- generated: experiment-config -->`` / ``<!-- generated: gantry-config -->``
    every table and key of an experiment file (``sagabot.evolution.config``) or a gantry file
    (``sagabot.hal.gantry.config``): its type, its default, its description (the field's
    docstring) and the values it accepts, in the words of the project's own check (the error a
    value far outside it gets, read from the project's own reader).
"""

from __future__ import annotations

import argparse
import ast
import atexit
import dataclasses
import inspect
import itertools
import re
import shutil
import tempfile
import textwrap
import typing
from pathlib import Path

import tomli_w
from mkdocs.plugins import event_priority

MARKER = re.compile(r"<!-- generated: ([a-z-]+) -->")
#: Values far out of any sensible range, tried on each key to read its check's words.
PROBES = {int: (-(10**9), 0, 10**9), float: (-1e9, 0.0, 1e9), str: ("?",)}


ROOT = Path(__file__).resolve().parents[2]
#: The repository's folders and where each lands in the installed package (pyproject.toml).
PACKAGE_DIRS = {
    "scripts": (),
    "files": ("files",),
    "model": ("model",),
    "hal": ("hal",),
    "evolution": ("evolution",),
    "gym": ("gym",),
}


@event_priority(100)
def on_config(config):
    """Point mkdocstrings at the package as it is installed: the repository keeps its parts in
    folders of their own (``hal/`` is ``sagabot.hal``), which the API reference's static reader
    cannot map, so it reads a tree of links laid out as the package (a temporary folder)."""
    tree = Path(tempfile.mkdtemp(prefix="sagabot-docs-"))
    atexit.register(shutil.rmtree, tree, ignore_errors=True)
    package = tree / "sagabot"
    package.mkdir()
    for folder, where in PACKAGE_DIRS.items():
        if where:
            (package / Path(*where)).symlink_to(ROOT / folder, target_is_directory=True)
        else:
            for path in (ROOT / folder).glob("*.py"):
                (package / path.name).symlink_to(path)
    handler = config["plugins"]["mkdocstrings"].config["handlers"].setdefault("python", {})
    handler["paths"] = [str(tree)]
    return config


def on_page_markdown(markdown: str, page, config, files) -> str:
    def generate(match: re.Match) -> str:
        what = match.group(1)
        if what not in GENERATORS:
            raise ValueError(f"{page.file.src_path}: unknown generated part {what!r}")
        return GENERATORS[what]()

    return MARKER.sub(generate, markdown)


# --- the command line --------------------------------------------------------------------------


def cli_reference() -> str:
    from sagabot.cli import build_parser

    parser = build_parser()
    return "\n".join(_commands(parser, "", level=2))


def _commands(parser: argparse.ArgumentParser, name: str, level: int) -> list[str]:
    """The usage and options of ``parser`` and of each command below it, one heading each."""
    lines: list[str] = []
    sub = _subcommands(parser)
    if name:
        lines += [f"{'#' * level} `sagabot {name}`", ""]
        if parser.description:
            lines += [_plain(parser.description), ""]
    if sub is None or not name:
        usage = parser.format_usage().removeprefix("usage: ").strip()
        lines += ["```", _unwrap_usage(usage), "```", ""]
        rows = [_option_row(action) for action in parser._actions if _documented(action)]
        if rows:
            lines += ["| argument | default | what it does |", "| --- | --- | --- |", *rows, ""]
    if sub is not None:
        helps = {a.dest: a.help for a in sub._choices_actions}
        for command, child in sub.choices.items():
            if not child.description and helps.get(command):
                child.description = helps[command]
            lines += _commands(child, f"{name} {command}".strip(), level)
    return lines


def _subcommands(parser: argparse.ArgumentParser) -> argparse._SubParsersAction | None:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action
    return None


def _documented(action: argparse.Action) -> bool:
    return not isinstance(action, argparse._HelpAction | argparse._SubParsersAction)


def _option_row(action: argparse.Action) -> str:
    if action.option_strings:
        flags = ", ".join(action.option_strings)
        if action.nargs != 0:
            metavar = action.metavar or action.dest.upper()
            if action.choices and not action.metavar:
                metavar = "{" + ",".join(map(str, action.choices)) + "}"
            flags += f" {metavar}" if action.nargs in (None, 1) else f" {metavar} ..."
    else:
        flags = action.metavar or action.dest
    default = action.default
    said = "default" in (action.help or "")  # the help gives the default in its own words
    if default in (None, False, [], argparse.SUPPRESS) or action.nargs == 0 or said:
        shown = ""
    else:
        shown = f"`{' '.join(map(str, default)) if isinstance(default, list) else default}`"
    return f"| `{flags}` | {shown} | {_cell(_plain(action.help or ''))} |"


def _unwrap_usage(usage: str) -> str:
    return re.sub(r"\s*\n\s+", " ", usage)


def _plain(text: str) -> str:
    return " ".join(text.replace("%%", "%").split())


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


# --- the configuration files -------------------------------------------------------------------


def experiment_reference() -> str:
    from sagabot.evolution.config import VARYING, ExperimentConfig, config_from_dict

    return _config_reference(ExperimentConfig, config_from_dict, none=VARYING)


def gantry_reference() -> str:
    from sagabot.hal.gantry.config import GantryConfig

    return _config_reference(GantryConfig, GantryConfig.from_dict, none=None)


def _config_reference(cls: type, read: typing.Callable, none: str | None) -> str:
    lines: list[str] = []
    default = cls()
    hints = typing.get_type_hints(cls)
    docs = _field_docs(cls)
    loose: list[tuple[str, str]] = []
    for field in dataclasses.fields(cls):
        hint = hints[field.name]
        if dataclasses.is_dataclass(hint):
            lines += _table(field.name, hint, getattr(default, field.name), read, none)
        else:
            table = field.metadata.get("sagabot.files.config")
            loose.append((table.table if table else "", field.name))
    for table, name in loose:
        value = getattr(default, name)
        key = f"{table}.{name}" if table else name
        lines += [f"### `[{table}]`", ""] if table else []
        lines += _rows_header()
        lines.append(_row(name, hints[name], value, docs.get(name, ""), key, read, none))
        lines.append("")
    return "\n".join(lines)


def _table(name: str, cls: type, default: object, read, none) -> list[str]:
    hints = typing.get_type_hints(cls)
    docs = _field_docs(cls)
    lines = [f"### `[{name}]`", ""]
    if cls.__doc__ and not cls.__doc__.startswith(f"{cls.__name__}("):
        lines += [_markdown(_plain(cls.__doc__)), ""]
    lines += _rows_header()
    for field in dataclasses.fields(cls):
        if not field.init:
            continue
        value = getattr(default, field.name)
        key = f"{name}.{field.name}"
        lines.append(
            _row(field.name, hints[field.name], value, docs.get(field.name, ""), key, read, none)
        )
    return [*lines, ""]


def _rows_header() -> list[str]:
    return ["| key | type | default | accepts | what it is |", "| --- | --- | --- | --- | --- |"]


def _row(name, hint, value, doc, key, read, none) -> str:
    shown = _toml_value(value, none)
    accepts = "; ".join(_accepts(key, hint, read))
    kind = _kind(hint, none)
    return f"| `{name}` | {kind} | `{shown}` | {_cell(accepts)} | {_cell(_markdown(_plain(doc)))} |"


def _kind(hint: object, none: str | None) -> str:
    names = {bool: "boolean", int: "integer", float: "number", str: "string"}
    if hint in names:
        return names[hint]
    args = typing.get_args(hint)
    if type(None) in args:
        inner = next(a for a in args if a is not type(None))
        return f'{_kind(inner, none)} or `"{none}"`'
    if typing.get_origin(hint) is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"array of {_kind(args[0], none)}s"
        return f"array of {len(args)} {_kind(args[0], none)}s"
    return str(hint)


def _toml_value(value: object, none: str | None) -> str:
    if value is None:
        return f'"{none}"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(v, none) for v in value) + "]"
    return tomli_w.dumps({"v": value}).strip().removeprefix("v = ")


def _accepts(key: str, hint: object, read) -> list[str]:
    """The project's own check's words for the values of ``key``: what it says of values far
    outside any sensible range."""
    table, _, name = key.rpartition(".")
    base = typing.get_args(hint)
    element = hint
    if typing.get_origin(hint) is tuple:
        element = base[0]
    elif type(None) in base:
        element = next(a for a in base if a is not type(None))
    said: list[str] = []
    for probe in PROBES.get(element, ()):
        value: object = probe
        if typing.get_origin(hint) is tuple:
            n = 3 if (len(base) == 2 and base[1] is Ellipsis) else len(base)
            value = [probe] * n
        data = _nested(key, value)
        try:
            read(data)
        except ValueError as error:
            words = _own_words(error, key, table, name)
            if words and words not in said:
                said.append(words)
    return said


def _nested(key: str, value: object) -> dict:
    data: dict = {}
    where = data
    parts = key.split(".")
    for part in parts[:-1]:
        where = where.setdefault(part, {})
    where[parts[-1]] = value
    return data


def _own_words(error: ValueError, key: str, table: str, name: str) -> str:
    where, problem = getattr(error, "where", ""), getattr(error, "problem", str(error))
    if where == key:
        words = problem
    elif where == table and re.match(rf"(\w+\.)?{name} ", problem):
        words = re.sub(rf"^(\w+\.)?{name} ", "", problem)
    else:
        return ""
    if words.startswith("expected "):
        return ""  # the type's own message: the type column says it
    return re.sub(r",? got .*$", "", words, flags=re.DOTALL)


def _markdown(text: str) -> str:
    """A docstring's ``code`` spans as Markdown's."""
    return re.sub(r"``([^`]+)``", r"`\1`", text)


def _field_docs(cls: type) -> dict[str, str]:
    """Each field's docstring: the string literal on the line after it in the class body."""
    source = textwrap.dedent(inspect.getsource(cls))
    body = ast.parse(source).body[0].body
    docs: dict[str, str] = {}
    for before, after in itertools.pairwise(body):
        if (
            isinstance(before, ast.AnnAssign)
            and isinstance(before.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[before.target.id] = inspect.cleandoc(after.value.value)
    return docs


GENERATORS = {
    "cli": cli_reference,
    "experiment-config": experiment_reference,
    "gantry-config": gantry_reference,
}
