"""The project's TOML files, read into frozen dataclasses and written back, one way for all three.

The experiment (``sagabot.evolution.config``), the gantry (``sagabot.hal.gantry.config``) and the
head camera's calibration (``sagabot.hal.gantry.calibration``) are each a dataclass: a nested
dataclass is a table, a ``tuple[D, ...]`` of a dataclass an array of tables (``[[views]]``), any
other field a key. Values are converted from the fields' type hints:

| type hint | the value in the file |
| --- | --- |
| ``bool`` | true or false |
| ``int`` | an integer (not a boolean) |
| ``float`` | a finite number (an integer is taken as a float) |
| ``str`` | a string |
| ``tuple[float, float]`` ... | an array of that many values, each of its type |
| ``X`` or ``None`` | X, or the string that stands for None (``none=``, e.g. "varying") |

A field with a default may be left out; one without is required. A field's metadata may hold a
``FieldHook`` (``dataclasses.field(metadata=hook(...))``): the type its value has in the file
and the functions between the two (numpy arrays, say), or the file table its key lives in when
that is not its dataclass's own.

Checks of values stay in each dataclass's ``__post_init__``: it raises ValueError, or ConfigError
with ``where`` the key below that dataclass, and this module adds the source and the table. Every
error reads:

    {source}: {table.key}: {problem}

the source being the file (or ``config``, ``--set``: where the data came from), the problem
``expected {what}, got {value!r}``, ``unknown key, expected one of ...``, ``missing, expected
...``, or the check's own words (``must be > 0, got -3``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import tomli_w

from sagabot.files.atomic import write_text

T = TypeVar("T")

#: The source that errors name for data that came from no file.
NO_FILE = "config"
_HOOK = "sagabot.files.config"


class ConfigError(ValueError):
    """A configuration file, table or value is wrong: ``{source}: {where}: {problem}``, the
    parts that are known. ``where`` is a dotted key (``serial.baud``, ``views[0].crop``)."""

    def __init__(self, problem: str, *, where: str = "", source: str = "") -> None:
        self.problem, self.where, self.source = problem, where, source
        super().__init__(": ".join(part for part in (source, where, problem) if part))


@dataclasses.dataclass(frozen=True)
class FieldHook:
    """How one field differs from what its type hint says."""

    file_type: Any = None
    """The type hint of the value in the file, when not the field's own."""
    read: Callable[[Any], Any] | None = None
    """The field's value from the file's (already converted to ``file_type``)."""
    write: Callable[[Any], Any] | None = None
    """The file's value (of ``file_type``) from the field's."""
    table: str | None = None
    """The table the key is in, below its dataclass's, when not its dataclass's own."""


def hook(
    *,
    file_type: Any = None,
    read: Callable[[Any], Any] | None = None,
    write: Callable[[Any], Any] | None = None,
    table: str | None = None,
) -> dict[str, FieldHook]:
    """A field's metadata: ``dataclasses.field(metadata=hook(...))`` (see ``FieldHook``)."""
    return {_HOOK: FieldHook(file_type, read, write, table)}


def is_int(value: object) -> bool:
    """Whether ``value`` is an integer (a bool is not)."""
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value: object) -> bool:
    """Whether ``value`` is a finite number (a bool is not)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


# --- reading -----------------------------------------------------------------------------------


def read_toml(
    path: str | os.PathLike[str], *, error: type[ConfigError] = ConfigError, what: str = "file"
) -> dict[str, Any]:
    """The tables of the TOML file at ``path``; ``error`` naming the file (and ``what`` it is)
    if it cannot be read or is not TOML."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as failure:
        reason = failure.strerror or str(failure)
        raise error(f"cannot read the {what}: {reason}", source=str(path)) from failure
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as failure:
        raise error(f"not valid TOML: {failure}", source=str(path)) from failure


def from_table(
    cls: type[T],
    data: object,
    *,
    source: str = NO_FILE,
    error: type[ConfigError] = ConfigError,
    none: str | None = None,
) -> T:
    """``cls`` built from parsed TOML ``data``, every key checked; ``error`` naming ``source``
    and the key if anything is wrong. ``none`` is the string that stands for None."""
    return _read_table(cls, data, "", _Context(source, error, none))


def load_file(
    cls: type[T],
    path: str | os.PathLike[str],
    *,
    error: type[ConfigError] = ConfigError,
    what: str = "file",
    none: str | None = None,
) -> T:
    """``cls`` read from the TOML file at ``path``; errors name the file."""
    data = read_toml(path, error=error, what=what)
    return from_table(cls, data, source=str(path), error=error, none=none)


@dataclasses.dataclass(frozen=True)
class _Context:
    source: str
    error: type[ConfigError]
    none: str | None

    def fail(self, where: str, problem: str) -> ConfigError:
        return self.error(problem, where=where, source=self.source)


class _Mismatch(Exception):
    """A value is not of its type hint."""


def _join(where: str, key: str) -> str:
    if not where or not key:
        return where or key
    return f"{where}{key}" if key.startswith("[") else f"{where}.{key}"


def _hook(field: dataclasses.Field) -> FieldHook:
    return field.metadata.get(_HOOK, FieldHook())


def _required(field: dataclasses.Field) -> bool:
    return field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING


def _optional(hint: object) -> object | None:
    """X of a hint ``X | None``, else None."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return args[0]
    return None


def _table_array(hint: object) -> type | None:
    """D of a hint ``tuple[D, ...]`` with D a dataclass (an array of tables), else None."""
    args = typing.get_args(hint)
    is_array = typing.get_origin(hint) is tuple and len(args) == 2 and args[1] is Ellipsis
    return args[0] if is_array and dataclasses.is_dataclass(args[0]) else None


_NAMES = {
    bool: ("true or false", "booleans"),
    int: ("an integer", "integers"),
    float: ("a finite number", "finite numbers"),
    str: ("a string", "strings"),
}


def _describe(hint: object, ctx: _Context, plural: bool = False) -> str:
    """What a value of ``hint`` is, in the words of an error: "an array of 2 finite numbers"."""
    if hint in _NAMES:
        return _NAMES[hint][plural]
    if dataclasses.is_dataclass(hint):
        return "tables" if plural else "a table"
    inner = _optional(hint)
    if inner is not None:
        return f'{_describe(inner, ctx, plural)} or "{ctx.none}"'
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            items = _describe(args[0], ctx, plural=True)
        elif len(set(args)) == 1:
            items = f"{len(args)} {_describe(args[0], ctx, plural=True)}"
        else:
            items = "[" + ", ".join(_describe(a, ctx) for a in args) + "]"
        return f"arrays of {items}" if plural else f"an array of {items}"
    return str(hint)


def _value(hint: object, value: object, ctx: _Context) -> object:
    """``value`` as ``hint`` (not a dataclass), or _Mismatch."""
    if hint is bool:
        if isinstance(value, bool):
            return value
    elif hint is int:
        if is_int(value):
            return value
    elif hint is float:
        if is_number(value):
            return float(value)
    elif hint is str:
        if isinstance(value, str):
            return value
    elif _optional(hint) is not None:
        if ctx.none is None:
            raise TypeError(f"{hint} needs the string that stands for None (none=)")
        return None if value == ctx.none else _value(_optional(hint), value, ctx)
    elif typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if isinstance(value, list | tuple):
            if len(args) == 2 and args[1] is Ellipsis:
                return tuple(_value(args[0], v, ctx) for v in value)
            if len(value) == len(args):
                return tuple(_value(a, v, ctx) for a, v in zip(args, value, strict=True))
    else:
        raise TypeError(f"the config files have no conversion for {hint!r}")
    raise _Mismatch


def _convert(hint: object, value: object, where: str, ctx: _Context) -> object:
    """``value`` as ``hint``, or ctx's error naming ``where`` and what was expected."""
    if dataclasses.is_dataclass(hint):
        return _read_table(hint, value, where, ctx)
    item = _table_array(hint)
    if item is not None:
        if not (isinstance(value, list) and all(isinstance(v, dict) for v in value)):
            raise ctx.fail(where, f"expected {_describe(hint, ctx)}, got {value!r}")
        return tuple(_read_table(item, v, f"{where}[{k}]", ctx) for k, v in enumerate(value))
    try:
        return _value(hint, value, ctx)
    except _Mismatch:
        raise ctx.fail(where, f"expected {_describe(hint, ctx)}, got {value!r}") from None


def _relocated(error: ValueError, where: str, ctx: _Context) -> ConfigError:
    """``error`` raised by a check below ``where``, as ctx's error naming the source."""
    if isinstance(error, ConfigError):
        if error.source:
            return error
        kind = type(error) if isinstance(error, ctx.error) else ctx.error
        return kind(error.problem, where=_join(where, error.where), source=ctx.source)
    return ctx.fail(where, str(error))


def _read_field(
    field: dataclasses.Field, hint: object, value: object, where: str, ctx: _Context
) -> object:
    h = _hook(field)
    converted = _convert(hint if h.file_type is None else h.file_type, value, where, ctx)
    if h.read is None:
        return converted
    try:
        return h.read(converted)
    except ValueError as error:
        raise _relocated(error, where, ctx) from error


def _read_keys(
    fields: dict[str, dataclasses.Field],
    hints: dict[str, object],
    data: object,
    where: str,
    ctx: _Context,
    extra: tuple[str, ...] = (),
) -> dict[str, object]:
    """The fields' values from the table ``data`` at ``where``, which may hold ``extra`` keys
    too (tables read elsewhere)."""
    if not isinstance(data, dict):
        raise ctx.fail(where, f"expected a table, got {data!r}")
    known = [*fields, *(t for t in extra if t not in fields)]
    for key in data:
        if key not in known:
            every_table = all(dataclasses.is_dataclass(hints[k]) for k in fields)
            kind = "table" if every_table else "key"
            raise ctx.fail(_join(where, key), f"unknown {kind}, expected one of {', '.join(known)}")
    values = {}
    for name, field in fields.items():
        if name in data:
            values[name] = _read_field(field, hints[name], data[name], _join(where, name), ctx)
        elif _required(field):
            hint = hints[name] if _hook(field).file_type is None else _hook(field).file_type
            raise ctx.fail(_join(where, name), f"missing, expected {_describe(hint, ctx)}")
    return values


def _read_table(cls: type[T], data: object, where: str, ctx: _Context) -> T:
    hints = typing.get_type_hints(cls)
    own: dict[str, dataclasses.Field] = {}
    moved: dict[str, dict[str, dataclasses.Field]] = {}
    for field in dataclasses.fields(cls):
        if field.init:
            table = _hook(field).table
            (own if table is None else moved.setdefault(table, {}))[field.name] = field
    kwargs = _read_keys(own, hints, data, where, ctx, extra=tuple(moved))
    for table, fields in moved.items():
        sub = typing.cast(dict, data).get(table, {})
        kwargs |= _read_keys(fields, hints, sub, _join(where, table), ctx)
    try:
        return cls(**kwargs)
    except ValueError as error:
        raise _relocated(error, where, ctx) from error


# --- writing -----------------------------------------------------------------------------------


def to_table(obj: object, *, none: str | None = None) -> dict[str, Any]:
    """Plain data of a config dataclass, every key written out: what its file holds (tuples as
    lists, None as ``none``); ``from_table`` reads it back."""
    return _write_table(obj, none)


def toml_text(obj: object, *, none: str | None = None, header: str = "") -> str:
    """A config dataclass as TOML (``header``: comment lines to put first)."""
    return header + tomli_w.dumps(to_table(obj, none=none))


def save_file(
    obj: object, path: str | os.PathLike[str], *, none: str | None = None, header: str = ""
) -> Path:
    """Write a config dataclass as a TOML file, atomically; return the path."""
    return write_text(path, toml_text(obj, none=none, header=header))


def _write_table(obj: object, none: str | None) -> dict[str, Any]:
    hints = typing.get_type_hints(type(obj))
    out: dict[str, Any] = {}
    moved: dict[str, dict[str, Any]] = {}
    for field in dataclasses.fields(typing.cast(Any, obj)):
        if not field.init:
            continue
        h = _hook(field)
        value = getattr(obj, field.name)
        if h.write is not None:
            value = h.write(value)
        plain = _plain(hints[field.name] if h.file_type is None else h.file_type, value, none)
        (out if h.table is None else moved.setdefault(h.table, {}))[field.name] = plain
    for table, values in moved.items():
        out.setdefault(table, {}).update(values)
    return out


def _plain(hint: object, value: object, none: str | None) -> object:
    if dataclasses.is_dataclass(hint):
        return _write_table(value, none)
    inner = _optional(hint)
    if inner is not None:
        if value is None:
            if none is None:
                raise TypeError(f"{hint} needs the string that stands for None (none=)")
            return none
        hint = inner
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        values = typing.cast(tuple, value)
        if len(args) == 2 and args[1] is Ellipsis:
            return [_plain(args[0], v, none) for v in values]
        return [_plain(a, v, none) for a, v in zip(args, values, strict=True)]
    if hint is float:
        return float(typing.cast(float, value))
    return value
