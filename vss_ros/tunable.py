"""A tunable setting declared once: name, unit, range, default and text.

Config dataclasses declare their fields with ``tunable(...)``; the ROS parameter
descriptors, the validation, the command-line flags and the documented parameter file are
derived from these declarations (``vss_ros.settings``). An "off" value is always written
as 0 (``off``), never as infinity: a ROS parameter range cannot hold infinity.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math


@dataclass(frozen=True)
class Tunable:
    """One setting: ``low``/``high`` its range (None: a bool), ``off`` what 0 means when
    0 switches it off, ``slot`` the kernels' configuration slot it fills as it is."""

    name: str
    default: float | int | bool
    unit: str
    low: float | None
    high: float | None
    text: str
    integer: bool = False
    off: str = ''
    slot: int | None = None

    @property
    def is_bool(self) -> bool:
        return self.low is None

    def check(self, value) -> str | None:
        """Why ``value`` is not acceptable (None if it is)."""
        if self.is_bool:
            return None if isinstance(value, bool) else \
                f'{self.name} must be true or false, got {value!r}'
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'{self.name} must be a number [{self.unit}], got {value!r}'
        if math.isnan(value):
            return f'{self.name} must be a number [{self.unit}], got {value!r}'
        if not math.isfinite(value):
            return f'{self.name} must be finite, got {value!r}' + \
                (f' (0: {self.off})' if self.off else '')
        if self.integer and int(value) != value:
            return f'{self.name} must be an integer, got {value!r}'
        if not self.low <= value <= self.high:
            return f'{self.name} = {value} is outside {self.low:g} .. {self.high:g} {self.unit}'
        return None

    @property
    def description(self) -> str:
        """The text, with what 0 means where 0 switches the setting off."""
        return f'{self.text}; 0: {self.off}' if self.off else self.text

    def describe(self) -> str:
        """The text with unit, range and default, as a parameter descriptor shows it."""
        rng = '' if self.is_bool else f' [{self.unit}, {self.low:g} .. {self.high:g}]'
        off = f'; 0: {self.off}' if self.off else ''
        return f'{self.text}{off}{rng}'


def tunable(default, unit: str, low: float | None, high: float | None, text: str, *,
            integer: bool = False, off: str = '', slot: int | None = None, name: str = ''):
    """A dataclass field declared as a ``Tunable`` (``name``: the parameter's name when it
    is not the field's)."""
    t = Tunable(name, default, unit, low, high, text, integer, off, slot)
    return field(default=default, metadata={'tunable': t})


def tunables_of(cls) -> tuple[Tunable, ...]:
    """The ``Tunable`` of each field of a config dataclass, named."""
    out = []
    for f in fields(cls):
        t = f.metadata['tunable']
        out.append(replace(t, name=t.name or f.name))
    return tuple(out)


def field_of(cls, name: str) -> str:
    """The field of ``cls`` that parameter ``name`` sets."""
    for f in fields(cls):
        if (f.metadata['tunable'].name or f.name) == name:
            return f.name
    raise KeyError(name)


def validate(obj, error: type[Exception] = ValueError) -> None:
    """Raise ``error`` naming the first field of ``obj`` out of its range."""
    for f, t in zip(fields(obj), tunables_of(type(obj))):
        reason = t.check(getattr(obj, f.name))
        if reason:
            raise error(reason)
