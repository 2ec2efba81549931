"""The one error every parameter dataclass raises for a refused value: the field, its value and why.

Shared by mission/, controller/ and sim/, so that a scenario file's reader reports any
refusal against its own key without reading the message's text.
"""

from __future__ import annotations

from typing import Callable

__all__ = ["SettingError"]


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

    def reason(self, name: Callable[[str], str] = str) -> str:
        """``why`` with each field of ``refs`` spelled by ``name`` (the field's own name by default)."""
        return self.why.format(*(name(ref) for ref in self.refs))
