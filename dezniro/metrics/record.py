"""Metrics as typed values: a frozen dataclass per task whose fields are the metric names.

A task's ``Metrics`` class derives from ``MetricsRecord``. Its fields, with the unit in the name as in
``metrics.json`` (``brick_tilt_deg``, ``rise_time_s``), are the metrics it reports; nothing keeps a second
list. Three kinds of field:

- a value (``float``, ``int``, ``bool``, ``str``, or one of them ``| None`` for "not measured"): the metric of
  the field's name;
- another record (or ``None``, or one of a union of records): its metrics in place, under their own names;
  ``None`` reports none of them (a torque run without ``[throw]`` has no throw metrics);
- a family, ``family("peak_torque_{}_Nm")`` on a ``Mapping[str, value]`` (or ``Mapping[str, record]``, whose
  names follow the template's text): one metric per key, ``peak_torque_s0_Nm``. Keys are the model's names
  (joints, rows, targets) and contain no ``{``.

``flat()`` is what ``metrics.json`` holds; ``names()`` what a success criterion may name, checked before
anything runs (a family's names as patterns).
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeVar, Union

Scalar = float | int | bool | str | None
R = TypeVar("R", bound="MetricsRecord")


def family(template: str) -> Any:
    """A field of one metric per key, named by ``template`` with ``{}`` for the key (``"row_{}_"`` for a
    family of records: each record's names follow it)."""
    if template.count("{}") != 1:
        raise ValueError(f"a family's template has one '{{}}' for the key, got {template!r}")
    return dataclasses.field(default_factory=dict, metadata={"family": template})


@dataclass(frozen=True)
class MetricsRecord:
    """The base of every task's metrics (see the module docstring)."""

    def flat(self) -> dict[str, Scalar]:
        """The metrics by name, as ``metrics.json`` writes them."""
        out: dict[str, Scalar] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            template = f.metadata.get("family")
            if template is not None:
                for key, item in value.items():
                    if isinstance(item, MetricsRecord):
                        prefix, suffix = template.split("{}")
                        out.update({prefix + key + suffix + k: v for k, v in item.flat().items()})
                    else:
                        out[template.replace("{}", str(key))] = item
            elif isinstance(value, MetricsRecord):
                out.update(value.flat())
            elif value is None and _record_types(type(self), f.name):
                continue  # a group not measured in this run: none of its names
            else:
                out[f.name] = value
        return out

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Every metric name the record can report: plain names, and a family's as a regular expression."""
        return _names(cls)

    @classmethod
    def reports(cls, name: str) -> bool:
        """True if ``name`` is one of the record's metrics (a family's for some key)."""
        return any(n == name or (n.startswith("^") and re.fullmatch(n[1:], name)) for n in cls.names())

    @classmethod
    def described(cls) -> str:
        """The names for an error message: families with ``<key>`` in place of the key."""
        return ", ".join(sorted(n[1:].replace("(.+)", "<key>").replace("\\", "") if n.startswith("^") else n
                                for n in cls.names()))


_HINTS: dict[type, dict[str, Any]] = {}  # per class: its hints never change, and every field written asks


def _hints(cls: type) -> dict[str, Any]:
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _record_types(cls: type, name: str) -> list[type[MetricsRecord]]:
    """The record classes a field may hold (itself, optional, one of a union, or a family's values)."""
    return [c for c in _unwrap(_hints(cls)[name]) if isinstance(c, type) and issubclass(c, MetricsRecord)]


def _unwrap(hint: Any) -> list[Any]:
    """The types a hint may hold: the members of a union, a mapping's values."""
    origin = typing.get_origin(hint)
    if origin in (Union, types.UnionType):
        return [t for arg in typing.get_args(hint) for t in _unwrap(arg)]
    if origin is not None and isinstance(origin, type) and issubclass(origin, Mapping):
        return _unwrap(typing.get_args(hint)[1])
    return [hint]


def _names(cls: type[MetricsRecord]) -> tuple[str, ...]:
    if cls not in _NAMES:
        _NAMES[cls] = _derive_names(cls)
    return _NAMES[cls]


_NAMES: dict[type, tuple[str, ...]] = {}


def _derive_names(cls: type[MetricsRecord]) -> tuple[str, ...]:
    out: list[str] = []
    for f in dataclasses.fields(cls):
        template = f.metadata.get("family")
        inner = _record_types(cls, f.name)
        if template is not None:
            prefix, suffix = (re.escape(part) for part in template.split("{}"))
            for n in (n for record in inner for n in record.names()):
                tail = n[1:] if n.startswith("^") else re.escape(n)
                out.append(f"^{prefix}(.+){suffix}{tail}")
            if not inner:
                out.append(f"^{prefix}(.+){suffix}")
        elif inner:
            out.extend(n for record in inner for n in record.names() if n not in out)
        else:
            out.append(f.name)
    return tuple(out)
