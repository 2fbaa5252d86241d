"""Turn plain TOML data into frozen dataclasses, validating every key before anything runs.

A dataclass field may carry bounds in its metadata::

    kp: float = field(metadata={"min": 0.0, "unit": "N·m/rad"})
    duration_s: float = field(metadata={"gt": 0.0})

Supported field types: ``bool``, ``int``, ``float``, ``str``, ``Literal[...]``, nested dataclasses,
``tuple[T, ...]``, fixed ``tuple[T, T, T]``, ``dict[str, T]`` and ``X | None``. Every error names the file,
the dotted key and what was expected, in one line.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

from dezniro.errors import ScenarioError

T = TypeVar("T")


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if tp is float:
        return "a finite number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if dataclasses.is_dataclass(tp):
        return "a table"
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_type_name(args[0])}s"
        return f"a list of {len(args)} items ({', '.join(_type_name(a) for a in args)})"
    if origin is dict:
        return f"a table of {_type_name(get_args(tp)[1])}s"
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(tp) if a is not type(None))
    return str(tp)


class _Ctx:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, message: str) -> typing.NoReturn:
        raise ScenarioError(f"{self.source}: key '{key}': {message}")


def _convert(tp: Any, value: Any, key: str, ctx: _Ctx, meta: Mapping[str, Any]) -> Any:
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        members = [a for a in get_args(tp) if a is not type(None)]
        if value is None:
            return None
        if len(members) == 1:
            return _convert(members[0], value, key, ctx, meta)
        errors: list[ScenarioError] = []
        for arg in members:
            try:
                return _convert(arg, value, key, ctx, meta)
            except ScenarioError as err:
                if _shaped_like(arg, value):
                    errors.append(err)
        if len(errors) == 1:  # the value has one member's shape: that member's error says what is wrong (a range)
            raise errors[0]
        ctx.fail(key, f"expected {_type_name(tp)}, got {value!r}")
    if tp is bool:
        if not isinstance(value, bool):
            ctx.fail(key, f"expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            ctx.fail(key, f"expected an integer, got {value!r}")
        return _check_bounds(value, key, ctx, meta)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            ctx.fail(key, f"expected a number, got {value!r}")
        try:
            number = float(value)
        except OverflowError:  # a TOML integer beyond a float's range
            ctx.fail(key, f"expected a finite number{_range(meta)}, got an integer of {len(str(abs(value)))} digits")
        if not math.isfinite(number):
            ctx.fail(key, f"expected a finite number{_range(meta)}, got {value!r}")
        return _check_bounds(number, key, ctx, meta)
    if tp is str:
        if not isinstance(value, str):
            ctx.fail(key, f"expected a string, got {value!r}")
        return value
    if origin is Literal:
        if value not in get_args(tp):
            ctx.fail(key, f"expected {_type_name(tp)}, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list):
            ctx.fail(key, f"expected {_type_name(tp)}, got {value!r}")
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            seq = tuple(_convert(args[0], v, f"{key}[{i}]", ctx, meta) for i, v in enumerate(value))
            if "min_len" in meta and len(seq) < meta["min_len"]:
                ctx.fail(key, f"expected at least {meta['min_len']} items, got {len(seq)}")
            return seq
        if len(value) != len(args):
            ctx.fail(key, f"expected {_type_name(tp)}, got {len(value)} items")
        return tuple(_convert(a, v, f"{key}[{i}]", ctx, meta) for i, (a, v) in enumerate(zip(args, value)))
    if origin is dict:
        if not isinstance(value, dict):
            ctx.fail(key, f"expected {_type_name(tp)}, got {value!r}")
        _, vt = get_args(tp)
        return {str(k): _convert(vt, v, f"{key}.{k}", ctx, meta) for k, v in value.items()}
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            ctx.fail(key, f"expected a table, got {value!r}")
        return _build(tp, value, key, ctx)
    raise TypeError(f"unsupported field type {tp!r} at {key}")  # a programming error, not user input


def _shaped_like(tp: Any, value: Any) -> bool:
    """Whether ``value`` has the outer shape of ``tp`` (a number for a number, a list for a tuple, ...)."""
    origin = get_origin(tp)
    if tp in (int, float):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if tp is bool:
        return isinstance(value, bool)
    if tp is str or origin is Literal:
        return isinstance(value, str)
    if origin is tuple:
        return isinstance(value, list)
    return isinstance(value, dict)


def _range(meta: Mapping[str, Any]) -> str:
    """`` from LO to HI UNIT`` as the field's metadata states it (empty without bounds)."""
    lo = meta.get("min", meta.get("gt"))
    hi = meta.get("max")
    if lo is None and hi is None:
        return ""
    unit = f" {meta['unit']}" if "unit" in meta else ""
    return f" from {lo:g} to {hi:g}{unit}" if lo is not None and hi is not None else (
        f" >= {lo:g}{unit}" if lo is not None else f" <= {hi:g}{unit}")


def _check_bounds(value: float, key: str, ctx: _Ctx, meta: Mapping[str, Any]) -> Any:
    unit = f" {meta['unit']}" if "unit" in meta else ""
    if "min" in meta and value < meta["min"]:
        ctx.fail(key, f"expected a number >= {meta['min']}{unit}, got {value!r}")
    if "gt" in meta and value <= meta["gt"]:
        ctx.fail(key, f"expected a number > {meta['gt']}{unit}, got {value!r}")
    if "max" in meta and value > meta["max"]:
        ctx.fail(key, f"expected a number <= {meta['max']}{unit}, got {value!r}")
    return value


def _build(cls: type[T], data: Mapping[str, Any], prefix: str, ctx: _Ctx) -> T:
    hints = get_type_hints(cls)
    # cls is always a dataclass here (a Params or one of its sections); typing's DataclassInstance, the bound
    # that would say so, is typeshed's private protocol.
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    dot = f"{prefix}." if prefix else ""
    unknown = sorted(set(data) - set(fields))
    if unknown:
        ctx.fail(f"{dot}{unknown[0]}", f"unknown key; valid keys here: {', '.join(sorted(fields))}")
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        key = f"{dot}{name}"
        if name in data:
            kwargs[name] = _convert(hints[name], data[name], key, ctx, f.metadata)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            ctx.fail(key, f"missing; expected {_type_name(hints[name])}")
    obj = cls(**kwargs)
    check = getattr(obj, "check", None)
    if check is not None:
        problem = check()
        if problem is not None:
            sub, message = problem
            ctx.fail(f"{dot}{sub}", message)
    return obj


def from_dict(cls: type[T], data: Mapping[str, Any], source: str, prefix: str = "") -> T:
    """Build ``cls`` from ``data``, raising ``ScenarioError`` naming ``source`` and the key on any problem.

    A dataclass may define ``check(self) -> tuple[str, str] | None`` for cross-field rules; it returns the
    offending key (relative to the dataclass) and a message.
    """
    return _build(cls, data, prefix, _Ctx(source))
