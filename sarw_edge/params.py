"""Strict parameters: a dataclass parsed from a mapping (a node's ``params:``
in a device file, a scenario or game file) with errors that name the field."""

from __future__ import annotations

import dataclasses
import os
import types
import typing
from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

from sarw_edge.errors import ConfigError

P = TypeVar("P")


def parse_params(cls: type[P], data: Any, where: str = "params") -> P:
    """Build ``cls`` (a dataclass) from ``data``: unknown keys, wrong types and
    missing required fields raise :class:`ConfigError` naming ``where.field``."""
    return typing.cast(P, _value(cls, data, where))


def _value(tp: Any, v: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _value(typing.get_args(tp)[0], v, where)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if v is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _value(a, v, where)
            except ConfigError as err:
                errors.append(str(err))
        raise ConfigError(
            errors[0] if len(errors) == 1 else f"{where}: no accepted form: {'; '.join(errors)}", field=where
        )
    if origin is list:
        (item,) = typing.get_args(tp)
        if not isinstance(v, list):
            raise ConfigError(f"{where}: expected a list, got {type(v).__name__}", field=where)
        return [_value(item, x, f"{where}[{i}]") for i, x in enumerate(v)]
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            if not isinstance(v, (list, tuple)):
                raise ConfigError(f"{where}: expected a list, got {type(v).__name__}", field=where)
            return tuple(_value(args[0], x, f"{where}[{i}]") for i, x in enumerate(v))
        if not isinstance(v, (list, tuple)) or len(v) != len(args):
            raise ConfigError(f"{where}: expected a list of {len(args)} values, got {v!r}", field=where)
        return tuple(_value(a, x, f"{where}[{i}]") for i, (a, x) in enumerate(zip(args, v, strict=True)))
    if origin is dict:
        kt, vt = typing.get_args(tp)
        if not isinstance(v, dict):
            raise ConfigError(f"{where}: expected a mapping, got {type(v).__name__}", field=where)
        return {_value(kt, k, f"{where}.<key>"): _value(vt, x, f"{where}.{k}") for k, x in v.items()}
    if tp is Any:
        return v
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if v is None:
            v = {}
        if not isinstance(v, dict):
            raise ConfigError(f"{where}: expected a mapping, got {type(v).__name__}", field=where)
        hints = typing.get_type_hints(tp, include_extras=True)
        names = {f.name for f in dataclasses.fields(tp) if f.init}
        unknown = sorted(set(v) - names)
        if unknown:
            raise ConfigError(
                f"{where}: unknown field {unknown[0]!r} (known: {', '.join(sorted(names)) or 'none'})",
                field=f"{where}.{unknown[0]}",
            )
        kwargs = {}
        for f in dataclasses.fields(tp):
            if not f.init:
                continue
            if f.name in v:
                kwargs[f.name] = _value(hints[f.name], v[f.name], f"{where}.{f.name}")
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"{where}.{f.name}: required field missing", field=f"{where}.{f.name}")
        return tp(**kwargs)
    if isinstance(tp, type) and issubclass(tp, Enum):
        try:
            return tp(v)
        except ValueError:
            raise ConfigError(f"{where}: expected one of {[m.value for m in tp]}, got {v!r}", field=where) from None
    if tp is float:
        if type(v) in (int, float):
            return float(v)
        raise ConfigError(f"{where}: expected a number, got {v!r}", field=where)
    if tp is bool:
        if type(v) is bool:
            return v
        raise ConfigError(f"{where}: expected true or false, got {v!r}", field=where)
    if tp is int:
        if type(v) is int:
            return v
        raise ConfigError(f"{where}: expected an integer, got {v!r}", field=where)
    if tp is str:
        if type(v) is str:
            return v
        raise ConfigError(f"{where}: expected a string, got {v!r}", field=where)
    raise ConfigError(f"{where}: unsupported parameter type {tp!r}", field=where)


# --------------------------------------------------------------------------- parameters that name files


@dataclasses.dataclass(frozen=True)
class FileParam:
    """How a parameter that names a file or a folder is checked before
    anything starts.

    ``check(value, params)`` raises :class:`ConfigError` when the file is
    missing or does not parse, or when the value is empty but needed
    (``params``: the whole parsed dataclass, the value already resolved).
    ``resolve``: a relative file name is relative to the device file (else to
    where the node runs). ``names``: a value that is a plain name
    (:func:`is_plain_name`) names something built in, not a file.
    ``literal``: a value for which it holds names no file (a camera's
    ``device:0``); :meth:`resolved` leaves it as written."""

    check: typing.Callable[[str, Any], object]
    resolve: bool = True
    names: bool = False
    literal: typing.Callable[[str], bool] | None = None

    def resolved(self, value: str, base_dir: str | None) -> str:
        """``value`` as the node reads it: a relative file name joined to
        ``base_dir`` (the device file's folder) and made absolute; empty
        values, absolute ones, plain names (with ``names``), literal values
        and every value without ``resolve`` or ``base_dir`` as written."""
        if (
            not value
            or not self.resolve
            or base_dir is None
            or os.path.isabs(value)
            or (self.names and is_plain_name(value))
            or (self.literal is not None and self.literal(value))
        ):
            return value
        return os.path.abspath(os.path.join(base_dir, value))


_FILE_PARAM = "sarw_edge.file_param"


def file_param(
    default: str,
    check: typing.Callable[[str, Any], object],
    *,
    resolve: bool = True,
    names: bool = False,
    literal: typing.Callable[[str], bool] | None = None,
) -> Any:
    """A dataclass field (``map: str = file_param("", check_map)``) for a
    parameter that names a file or a folder: ``sarw-edge check`` and ``up``
    resolve and check it (:func:`file_params`), so a missing or broken file
    is an error naming the file and the field before any node starts."""
    return dataclasses.field(default=default, metadata={_FILE_PARAM: FileParam(check, resolve, names, literal)})


def file_params(cls: type[Any]) -> list[tuple[str, FileParam]]:
    """The fields of a parameters dataclass declared with :func:`file_param`."""
    if not dataclasses.is_dataclass(cls):
        return []
    return [(f.name, f.metadata[_FILE_PARAM]) for f in dataclasses.fields(cls) if _FILE_PARAM in f.metadata]


def check_file(value: str, field: str) -> Path:
    """``value`` names a file that can be read; else a :class:`ConfigError`
    naming ``field`` and the file (missing, a folder, unreadable)."""
    path = Path(value)
    if not path.exists():
        raise ConfigError(f"{field}: {value!r}: no such file", field=field)
    if not path.is_file():
        raise ConfigError(f"{field}: {value!r}: not a file", field=field)
    try:
        with path.open("rb"):
            pass
    except OSError as err:
        raise ConfigError(f"{field}: {value!r}: cannot read: {err.strerror}", field=field) from None
    return path


def check_folder(value: str, field: str) -> Path:
    """``value`` names a folder whose entries can be listed; else a
    :class:`ConfigError` naming ``field`` and the folder."""
    path = Path(value)
    if not path.exists():
        raise ConfigError(f"{field}: {value!r}: no such folder", field=field)
    if not path.is_dir():
        raise ConfigError(f"{field}: {value!r}: not a folder", field=field)
    try:
        with os.scandir(path) as entries:
            next(entries, None)
    except OSError as err:
        raise ConfigError(f"{field}: {value!r}: cannot read the folder: {err.strerror}", field=field) from None
    return path


def check_output_folder(value: str, field: str) -> Path:
    """``value`` names a file to write: the file need not exist, its folder
    must, and be writable (a typo in a path is an error, not a new folder
    somewhere); else a :class:`ConfigError` naming ``field``."""
    if not value:
        raise ConfigError(f"{field}: expected a file name", field=field)
    parent = Path(value).parent
    if not parent.exists():
        raise ConfigError(f"{field}: {value!r}: the folder {str(parent)!r} does not exist", field=field)
    if not parent.is_dir():
        raise ConfigError(f"{field}: {value!r}: {str(parent)!r} is not a folder", field=field)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{field}: {value!r}: cannot write in the folder {str(parent)!r}", field=field)
    return Path(value)


def is_plain_name(value: str) -> bool:
    """A name (``paper-1h1r``), not a file: no suffix and no path separator."""
    return bool(value) and "/" not in value and "\\" not in value and "." not in value
