"""Typed dataclass configs mirrored to plain mappings (YAML / JSON files).

``from_mapping(cls, data, where)`` builds a (nested, frozen) dataclass from a mapping and
names the offending field on bad input (``InputError``: unknown key, wrong type, a tuple of
the wrong length); ``to_mapping(config)`` writes it back, so a dumped config loads unchanged.
Supported field types: bool, int, float, str, ``Literal[...]``, ``X | None``, fixed and
variadic tuples, ``dict[str, X]``, nested dataclasses, and ``Any`` (passed through). It is the
one parser of the package: run configs, training configs, calibration and metadata files,
prompts files and manual segment tables all go through it.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, TypeVar

from r2rdreamer.core.errors import InputError

C = TypeVar("C")


def from_mapping(cls: type[C], data: Any, where: str) -> C:
    """An instance of dataclass ``cls`` from ``data`` (missing keys keep their defaults)."""
    if data is None:
        data = {}
    if isinstance(data, cls):
        return data
    if not isinstance(data, dict):
        raise InputError(f"must be a mapping, got {type(data).__name__}", where or None)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise InputError(f"unknown key {unknown[0]!r} (known: {', '.join(sorted(fields))})", where or None)
    missing = [n for n, f in fields.items() if n not in data and f.default is dataclasses.MISSING
               and f.default_factory is dataclasses.MISSING]
    if missing:
        raise InputError(f"missing required key {missing[0]!r}", where or None)
    hints = typing.get_type_hints(cls)
    values = {name: _convert(hints[name], value, f"{where}.{name}" if where else name) for name, value in data.items()}
    try:
        return cls(**values)
    except InputError:
        raise
    except (TypeError, ValueError) as err:
        raise InputError(str(err), where or None) from None


def typed_settings(cls: type, data: dict[str, Any], where: str) -> dict[str, Any]:
    """Check ``data``'s keys and value types against dataclass ``cls``'s fields (a library's
    config: overrides of lerobot's ``DiffusionConfig``), converting lists to tuples where the
    field is a tuple. A field type this parser does not know passes its value through."""
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    try:
        hints = typing.get_type_hints(cls)
    except (NameError, TypeError):  # a foreign class whose annotations cannot be resolved here
        hints = {}
    out = {}
    for key, value in data.items():
        if key not in fields:
            raise InputError(f"not a setting of {cls.__name__}", f"{where}.{key}")
        try:
            out[key] = _convert(hints[key], value, f"{where}.{key}") if key in hints else value
        except InputError:
            raise
        except (TypeError, ValueError):  # a type outside this parser (enums, lists, unions of several)
            out[key] = value
    return out


def to_mapping(config: Any) -> Any:
    """Plain dicts / lists / scalars of a config (tuples become lists)."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {f.name: to_mapping(getattr(config, f.name)) for f in dataclasses.fields(config) if f.init}
    if isinstance(config, dict):
        return {str(k): to_mapping(v) for k, v in config.items()}
    if isinstance(config, (list, tuple)):
        return [to_mapping(v) for v in config]
    return config


def _convert(tp: Any, value: Any, where: str) -> Any:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(inner, value, where)
    if origin is typing.Literal:
        if value not in args:
            raise InputError(f"must be one of {', '.join(map(repr, args))}, got {value!r}", where)
        return value
    if dataclasses.is_dataclass(tp):
        return from_mapping(tp, value, where)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise InputError(f"must be a list, got {type(value).__name__}", where)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise InputError(f"must have {len(args)} entries, got {len(value)}", where)
        return tuple(_convert(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is dict:
        if not isinstance(value, dict):
            raise InputError(f"must be a mapping, got {type(value).__name__}", where)
        return {str(k): _convert(args[1], v, f"{where}.{k}") for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(f"must be true or false, got {value!r}", where)
        return value
    if tp in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (tp is int and not float(value).is_integer()):
            raise InputError(f"must be a number{' (integer)' if tp is int else ''}, got {value!r}", where)
        return tp(value)
    if tp is str:
        if not isinstance(value, str):
            raise InputError(f"must be a string, got {value!r}", where)
        return value
    raise TypeError(f"unsupported config field type {tp!r} at {where}")
