"""The vehicle's MAVLink parameters: a real set, listed, read and written by PARAM_* messages.

A parameter has a value, an allowed range and, for the plant's own parameters (``Tunable``),
what setting it changes in the plant: changing one changes the flight. The table keeps the
order in which the parameters were added: that order is PARAM_VALUE's ``param_index``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from mavlink.dialect import mavlink, message_name

__all__ = ["Tunable", "Parameter", "ParameterTable", "param_id", "MAX_NAME_LENGTH"]

MAX_NAME_LENGTH = 16
"""MAVLink's parameter names are at most 16 characters."""


@dataclass(frozen=True)
class Tunable:
    """A plant parameter exposed as a MAVLink parameter."""

    name: str
    read: Callable[[], float]
    write: Callable[[float], None]
    minimum: float
    maximum: float


@dataclass
class Parameter:
    """One parameter in force: its value, its range, and what applies a new value to the plant (if anything)."""

    name: str
    value: float
    minimum: float
    maximum: float
    apply: Callable[[float], None] | None = None


class ParameterTable:
    """A vehicle's parameters, by name, in the order a PARAM_REQUEST_LIST lists them."""

    def __init__(self) -> None:
        self._params: dict[str, Parameter] = {}

    def add(self, name: str, value: float, minimum: float, maximum: float,
            apply: Callable[[float], None] | None = None) -> None:
        """A new parameter; ``ValueError`` if its name does not fit MAVLink's 16 characters."""
        if len(name) > MAX_NAME_LENGTH:
            raise ValueError(f"parameter name {name!r} is longer than MAVLink's {MAX_NAME_LENGTH} characters")
        self._params[name] = Parameter(name, float(value), float(minimum), float(maximum), apply)

    def __contains__(self, name: object) -> bool:
        return name in self._params

    def names(self) -> list[str]:
        """Every parameter name, in index order."""
        return list(self._params)

    def value(self, name: str) -> float:
        """The value in force of ``name`` (``KeyError`` if there is no such parameter)."""
        return self._params[name].value

    def allows(self, name: str, value: float) -> bool:
        """Whether ``name`` exists and ``value`` is finite and inside its range."""
        p = self._params.get(name)
        return p is not None and math.isfinite(value) and p.minimum <= value <= p.maximum

    def assign(self, name: str, value: float) -> None:
        """Put ``value`` in force: applied to the plant first (when the parameter is the plant's), then kept."""
        p = self._params[name]
        if p.apply is not None:
            p.apply(value)
        p.value = float(value)

    def encode(self, codec: "mavlink.MAVLink", name: str):
        """The PARAM_VALUE message of ``name`` (REAL32, with the table's count and the parameter's index)."""
        names = list(self._params)
        return codec.param_value_encode(name.encode("ascii"), self._params[name].value,
                                        mavlink.MAV_PARAM_TYPE_REAL32, len(names), names.index(name))


def param_id(msg) -> str:
    """The parameter name of a PARAM_REQUEST_READ or PARAM_SET, without its NUL padding."""
    return message_name(msg.param_id)
