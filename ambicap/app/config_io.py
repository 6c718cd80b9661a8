"""Settings classes to and from tables (TOML, JSON), generically: what :mod:`ambicap.app.config` reads and writes.

A *section class* is a dataclass (every settings class of a run is one). Its settings are walked from
the class itself (:func:`settings_of`), so a field added or removed needs no change here:

* :func:`build` makes an instance from a table: unknown keys are errors suggesting the nearest known
  one (difflib), values are converted by the fields' annotations (``bool``, ``int``, ``float``, ``str``,
  tuples, ``X | None``, nested section classes as sub-tables), and the class's own checks
  (``__post_init__``) name the field; every error is one :class:`ConfigFileError` line
  ``source: [table] key: reason``. TOML has no null: the string ``"none"`` (:data:`NONE`) is None
  wherever None is allowed.
* :func:`plain` turns an instance into JSON values; :func:`toml_text` into commented TOML, the
  comments taken from the classes' own field documentation (``#:`` comments above a field, a
  trailing ``# ...`` on its line, and the docstring's ``name : text`` entries), the values formatted by
  ``tomli_w``.

A field's ``metadata={"omit": (names,)}`` leaves those fields of its section out of the table (they are
set elsewhere).
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
import re
import textwrap
import types
import typing
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

__all__ = [
    "NONE",
    "ConfigFileError",
    "build",
    "field_docs",
    "plain",
    "settings_of",
    "suggest",
    "toml_text",
    "toml_value",
]

#: how None is spelled in a TOML file
NONE = "none"


class ConfigFileError(ValueError):
    """A configuration file that cannot be used; the message is one line naming the file and the key."""


def settings_of(cls) -> list[tuple[str, Any, Any, dict]]:
    """(name, type, default, metadata) of each setting of the section class (dataclass) ``cls``."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = dataclasses.MISSING
        out.append((f.name, hints.get(f.name, Any), default, dict(f.metadata)))
    return out


def is_section(tp) -> bool:
    """Whether values of type ``tp`` are tables of settings (a dataclass)."""
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _union_args(tp) -> tuple | None:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return typing.get_args(tp)
    return None


def _section_type(tp):
    """The section class of a field typed ``tp`` (``X`` or ``X | None``), or None."""
    args = _union_args(tp)
    return next((t for t in (args or (tp,)) if is_section(t)), None)


def suggest(key: str, known, section: bool = False) -> str:
    """`` (did you mean 'x'?)`` (``section``: ``[x]``) for the known name nearest ``key``, or ``""``."""
    close = difflib.get_close_matches(str(key), [str(k) for k in known], n=1)
    if not close:
        return ""
    return f" (did you mean [{close[0]}]?)" if section else f" (did you mean {close[0]!r}?)"


def _at(table: str) -> str:
    return f"[{table}] " if table else ""


def _describe(value) -> str:
    return "a table" if isinstance(value, dict) else f"{type(value).__name__} {value!r}"


# ------------------------------------------------------------------------------------- reading
def build(cls, data, source: str, table: str = "", omit: tuple = ()):
    """An instance of section class ``cls`` from the table ``data`` (``table``: its dotted name, for errors).

    ``omit``: fields of ``cls`` that the table may not hold (set elsewhere). Raises :class:`ConfigFileError`.
    """
    if not isinstance(data, dict):
        raise ConfigFileError(f"{source}: {_at(table)}expected a table of settings, got {_describe(data)}")
    settings = {name: (tp, meta) for name, tp, _, meta in settings_of(cls) if name not in omit}
    for key in data:
        if key not in settings:
            if table:
                raise ConfigFileError(f"{source}: [{table}] unknown key {key!r}{suggest(key, settings)}")
            raise ConfigFileError(f"{source}: unknown section [{key}]{suggest(key, settings, section=True)}")
    kwargs = {key: _convert(value, *settings[key], source, table, key) for key, value in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        if isinstance(e, ConfigFileError):
            raise
        raise ConfigFileError(f"{source}: {_reason(e, cls, table)}") from None


def _reason(e: Exception, cls, table: str) -> str:
    """``[table] key: reason`` of an error the section class raised (``field``/``reason`` when it has them)."""
    key, reason = getattr(e, "field", None), getattr(e, "reason", None)
    text = str(e).splitlines()[0] if str(e).strip() else type(e).__name__
    if reason is None:
        text = re.sub(rf"^{cls.__name__}(\.(?=\w)|:\s*)", "", text)  # the class's name: the table says it
    if key is None:
        return f"{_at(table)}{text}"
    tp = next((tp for name, tp, _, _ in settings_of(cls) if name == key), None)
    if tp is not None and (_section_type(tp) is not None or (typing.get_origin(tp) or tp) is dict):
        return f"[{f'{table}.{key}' if table else key}] {reason or text}"  # about a section as a whole
    return f"{_at(table)}{key}: {reason or text}"


def _convert(value, tp, meta: dict, source: str, table: str, key: str):
    """``value`` of the file as a value of the field type ``tp``."""
    where = f"{source}: {_at(table)}{key}"
    args = _union_args(tp)
    if args is not None:
        if type(None) in args and (value is None or value == NONE):
            return None
        options = [a for a in args if a is not type(None)]
        errors = []
        for option in options:
            try:
                return _convert(value, option, meta, source, table, key)
            except ConfigFileError as e:
                errors.append(e)
        if len(errors) == 1:
            raise errors[0]
        names = ", ".join(getattr(a, "__name__", str(a)) for a in options)
        raise ConfigFileError(f"{where}: expected one of {names} or {NONE!r}, got {_describe(value)}")
    if is_section(tp):
        return build(tp, value, source, f"{table}.{key}" if table else key, omit=tuple(meta.get("omit", ())))
    origin = typing.get_origin(tp) or tp
    if tp is Any or tp is object:
        return None if value is None or value == NONE else _tuples(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigFileError(f"{where}: expected true or false, got {_describe(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigFileError(f"{where}: expected an integer, got {_describe(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigFileError(f"{where}: expected a number, got {_describe(value)}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigFileError(f"{where}: expected a string, got {_describe(value)}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, list | tuple):
            raise ConfigFileError(f"{where}: expected an array, got {_describe(value)}")
        items = typing.get_args(tp)
        if items:
            types_ = [items[0]] * len(value) if items[-1] is Ellipsis else list(items)
            if len(types_) != len(value):
                raise ConfigFileError(f"{where}: expected {len(types_)} values, got {len(value)}")
            value = [_convert(v, t, {}, source, table, key) for v, t in zip(value, types_)]
        return tuple(_tuples(v) for v in value) if origin is tuple else [_tuples(v) for v in value]
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigFileError(f"{where}: expected a table, got {_describe(value)}")
        return {k: (None if v == NONE else v) for k, v in value.items()}
    return value


def _tuples(value):
    """Arrays as tuples, nested ones too (the settings classes hold tuples)."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list | tuple) else value


# ------------------------------------------------------------------------------------- writing
def plain(value, omit: tuple = ()):
    """``value`` as JSON values: a section as a dict of its settings (but ``omit``), tuples as lists."""
    if is_section(type(value)):
        return {
            name: plain(getattr(value, name), tuple(meta.get("omit", ())))
            for name, _, _, meta in settings_of(type(value))
            if name not in omit
        }
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)  # an object given from Python (a skin model): named, not reloadable


def toml_value(value) -> str:
    """One TOML value; arrays on one line (``tomli_w`` puts each item on a line of its own)."""
    if value is None:
        return tomli_w.dumps({"v": NONE})[4:].rstrip("\n")
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    return tomli_w.dumps({"v": value})[4:].rstrip("\n")


_ROLE = re.compile(r":\w+:`~?([^`]+)`")


def _clean(text: str) -> str:
    """Field documentation as plain text: Sphinx roles and literals unmarked."""
    text = _ROLE.sub(lambda m: m.group(1).rsplit(".", 1)[-1] if "~" in m.group(0) else m.group(1), text)
    return re.sub(r"``([^`]*)``", r"\1", text)


def field_docs(cls) -> dict[str, str]:
    """Documentation of each setting of ``cls``, from its source (``#:`` comments, trailing comments)
    and from its docstring's ``name : text`` entries (``a, b : text`` documents both)."""
    docs: dict[str, list[str]] = {}
    entry: list[str] | None = None
    for line in (inspect.getdoc(cls) or "").splitlines():
        m = re.match(r"^(\w+(?:, \w+)*) : (.*)$", line)
        if m:
            entry = [m.group(2)]
            for name in m.group(1).split(", "):
                docs.setdefault(name, entry)
        elif entry is not None and line.startswith(" ") and line.strip():
            entry.append(line.strip())
        else:
            entry = None
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        source = ""
    block: list[str] = []
    for line in source.splitlines():
        s = line.strip()
        if s.startswith("#:"):
            block.append(s[2:].strip())
            continue
        m = re.match(r"^(\w+)\s*:[^=]*=[^#]*(?:#\s*(.*))?$", s)
        if m and (block or m.group(2)):
            docs[m.group(1)] = block + ([m.group(2)] if m.group(2) else [])
        block = []
    return {k: _clean(" ".join(v)) for k, v in docs.items()}


def _comment(text: str, width: int = 100) -> list[str]:
    return [f"# {line}" for line in textwrap.wrap(text, width - 2)] if text else []


def toml_text(value, table: str = "", omit: tuple = (), extra=None) -> list[str]:
    """Lines of commented TOML for the section ``value`` (``table``: its dotted name; "" for the top).

    Scalars and arrays first, then each sub-section as ``[table.name]`` with its documentation above
    it; a sub-section that is None is the scalar ``name = "none"``. ``extra(table, name, value)`` may
    return more comment lines for a setting (the filter options the template lists).
    """
    cls = type(value)
    docs = field_docs(cls)
    scalars, tables = [], []
    for name, _, _, meta in settings_of(cls):
        if name in omit:
            continue
        sub = getattr(value, name)
        if is_section(type(sub)) or (isinstance(sub, dict) and not table):
            tables.append((name, sub, meta))
        else:
            scalars.append((name, sub))
    lines: list[str] = []
    said = None
    for name, sub in scalars:
        doc = docs.get(name, "")
        if doc != said:  # "a, b : text" documents both: said once, above the first
            lines += _comment(doc)
        said = doc
        lines.append(f"{name} = {toml_value(plain(sub))}")
    for name, sub, meta in tables:
        dotted = f"{table}.{name}" if table else name
        lines += ["", *_comment(docs.get(name, "")), f"[{dotted}]"]
        if extra is not None:
            lines += extra(dotted, sub)
        if isinstance(sub, dict):
            lines += [f"{k} = {toml_value(plain(v))}" for k, v in sub.items()]
        else:
            lines += toml_text(sub, dotted, tuple(meta.get("omit", ())), extra)
    return lines
