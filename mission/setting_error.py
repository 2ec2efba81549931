"""The one error every parameter dataclass raises for a refused value: the field, its value and why.

Shared by mission/, controller/ and sim/, so that a scenario file's reader reports any
refusal against its own key without reading the message's text.
"""

from __future__ import annotations

import math
from typing import Callable

__all__ = ["SettingError", "check_positive", "check_non_negative", "check_integer", "check_choice", "check_above"]


class SettingError(ValueError):
    """A setting refused on construction: the owner's field, its value and why.

    ``str()`` reads ``CommandLimits.speed_min_m_s = 250.0: must be below speed_max_m_s = 200.0``.
    ``field`` may be a path into the owner (``states[1].speed_m_s``). Other fields named in the
    reason are ``{0}``, ``{1}``... in ``why`` and listed in ``refs``, so that a reader with its own
    names for the fields (a scenario file's keys) can word the same reason with them.
    """

    def __init__(self, owner: str, field: str, value: object, why: str, refs: tuple[str, ...] = ()) -> None:
        self.owner, self.field, self.value, self.why, self.refs = owner, field, value, why, refs
        super().__init__(f"{owner}.{field} = {value!r}: {self.reason()}")

    def __reduce__(self):
        """Pickled with its constructor's arguments, so that it crosses process pools and Dask workers whole."""
        return type(self), (self.owner, self.field, self.value, self.why, self.refs)

    def reason(self, name: Callable[[str], str] = str) -> str:
        """``why`` with each field of ``refs`` spelled by ``name`` (the field's own name by default)."""
        return self.why.format(*(name(ref) for ref in self.refs))


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_positive(owner: object, *names: str) -> None:
    """Each named field of ``owner`` is a finite number > 0, or ``SettingError``."""
    for name in names:
        value = getattr(owner, name)
        if not _is_number(value):
            raise SettingError(type(owner).__name__, name, value, "must be a finite number")
        if not value > 0:
            raise SettingError(type(owner).__name__, name, value, "must be > 0")


def check_non_negative(owner: object, *names: str) -> None:
    """Each named field of ``owner`` is a finite number >= 0, or ``SettingError``."""
    for name in names:
        value = getattr(owner, name)
        if not _is_number(value):
            raise SettingError(type(owner).__name__, name, value, "must be a finite number")
        if not value >= 0:
            raise SettingError(type(owner).__name__, name, value, "must be >= 0")


def check_integer(owner: object, name: str, minimum: int, symbol: str = "") -> None:
    """Field ``name`` of ``owner`` is an integer >= ``minimum`` (``symbol``: the paper's name, for the reason)."""
    value = getattr(owner, name)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise SettingError(type(owner).__name__, name, value, f"{symbol + ' ' if symbol else ''}must be an integer >= {minimum}")


def check_choice(owner: object, name: str, choices: tuple[str, ...]) -> None:
    """Field ``name`` of ``owner`` is one of ``choices``."""
    value = getattr(owner, name)
    if value not in choices:
        raise SettingError(type(owner).__name__, name, value, f"must be one of {choices}")


def check_above(owner: object, name: str, other: str) -> None:
    """Field ``name`` of ``owner`` exceeds field ``other``."""
    value, bound = getattr(owner, name), getattr(owner, other)
    if not value > bound:
        raise SettingError(type(owner).__name__, name, value, f"must exceed {{0}} = {bound}", (other,))
