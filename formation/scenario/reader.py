"""The scenario file's reader: walks the TOML tables along ``keys.SCENARIO`` and builds the dataclasses.

The reader checks only what a file alone can get wrong: a missing or unknown key, and a value
of the wrong TOML type (a string for a number, 2.5 for an integer, ``inf``). Every other check
is the dataclasses' (``__post_init__``); the ``ValueError`` one of them raises is reported as the
one line ``file: key = value: why``, with the key the schema gives for the refused field and
the value as the file wrote it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from formation.scenario.keys import SCENARIO, SCENARIO_UNCHECKED_PLANT, SHAPE, Fields, Items, Key, key_path
from formation.scenario.model import Scenario, ScenarioError
from mission.setting_error import SettingError

__all__ = ["Document", "build", "read_scenario"]

ABSENT = object()
"""A key the file does not give."""

_SEGMENT = re.compile(r"(\w+)((?:\[\d+\])*)")


def _segments(path: str) -> list[str | int]:
    """``start.states[1].speed_m_s`` -> ``["start", "states", 1, "speed_m_s"]``."""
    out: list[str | int] = []
    for part in path.split("."):
        match = _SEGMENT.fullmatch(part)
        out.append(match.group(1))
        out.extend(int(i) for i in re.findall(r"\d+", match.group(2)))
    return out


def _join(segments: list[str | int]) -> str:
    return "".join(f"[{s}]" if isinstance(s, int) else f".{s}" for s in segments).lstrip(".")


def shown(value: Any) -> str:
    """A value as the message shows it: Python's repr, inline tables as in TOML, arrays of tables counted."""
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {shown(v)}" for k, v in value.items()) + " }" if value else "{}"
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        return f"[{len(value)} table{'' if len(value) == 1 else 's'}]"
    return repr(value)


class Document:
    """A parsed scenario file, read key by key, so that every error names its key and no key goes unread."""

    def __init__(self, file: Path, data: dict) -> None:
        self.file, self.data, self.used = file, data, set()

    def fail(self, path: str, value: Any, why: str) -> ScenarioError:
        """The one-line refusal of ``path``'s ``value``."""
        return ScenarioError(f"{self.file}: {path} = {shown(value)}: {why}")

    def raw(self, path: str) -> Any:
        """The value at ``path`` as the file holds it, or ``ABSENT``."""
        node: Any = self.data
        for segment in _segments(path):
            if isinstance(segment, int):
                if not (isinstance(node, list) and segment < len(node)):
                    return ABSENT
            elif not (isinstance(node, dict) and segment in node):
                return ABSENT
            node = node[segment]
        return node

    def table(self, path: str, required: bool) -> dict | None:
        """The table at ``path`` (``""``: the top), marked as read; ``None`` if absent and not ``required``."""
        node, done = self.data, []
        segments = _segments(path) if path else []
        for i, segment in enumerate(segments):
            if segment not in (range(len(node)) if isinstance(segment, int) else node):
                if required:
                    raise ScenarioError(f"{self.file}: {_join(done + [segment])} is missing")
                return None
            node = node[segment]
            done.append(segment)
            self.used.add(_join(done))
            array = i + 1 < len(segments) and isinstance(segments[i + 1], int)  # checked by ``items``
            if not isinstance(node, list if array else dict):
                raise self.fail(_join(done), node, "expected a table")
        return node

    def value(self, path: str, key: Key) -> Any:
        """The value of ``key`` at ``path``, type-checked and in the field's units, or ``ABSENT``."""
        table_path, _, name = path.rpartition(".")
        table = self.table(table_path, key.required)
        if table is None or name not in table:
            if key.required:
                raise ScenarioError(f"{self.file}: {path} is missing")
            return ABSENT
        self.used.add(path)
        raw = table[name]
        problem = key.kind.check(raw)
        if problem is not None:
            suffix, bad, why = problem
            raise self.fail(path + suffix, bad, why)
        value = key.kind.coerce(raw)
        if key.convert is None:
            return value
        try:
            return key.convert(value)
        except ValueError as exc:
            raise self.fail(path, raw, str(exc)) from None

    def items(self, path: str) -> list[str]:
        """The paths (``obstacles[0]``, ...) of the array of tables at ``path`` (none if absent)."""
        table_path, _, name = path.rpartition(".")
        table = self.table(table_path, False)
        if table is None or name not in table:
            return []
        self.used.add(path)
        value = table[name]
        if not isinstance(value, list):
            raise self.fail(path, value, "expected a list")
        for i, item in enumerate(value):
            if not isinstance(item, dict):
                raise self.fail(f"{path}[{i}]", item, "expected a table")
        return [f"{path}[{i}]" for i in range(len(value))]

    def finish(self) -> None:
        """Refuse the first key of the file that no schema entry read."""
        def walk(node: Any, path: str) -> None:
            children = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
            for name, child in children:
                child_path = f"{path}[{name}]" if isinstance(name, int) else f"{path}.{name}".lstrip(".")
                if child_path not in self.used:
                    raise ScenarioError(f"{self.file}: {child_path} is not a known key")
                if isinstance(child, dict) or (isinstance(child, list) and all(isinstance(c, dict) for c in child)):
                    walk(child, child_path)

        walk(self.data, "")


def build(doc: Document, spec: Fields, prefix: str = "", defaults: dict | None = None, given: dict | None = None):
    """``spec.cls`` from the file: each field from its key (``given`` ones as they are; ``defaults`` if absent)."""
    values = dict(given or {})
    for name, entry in spec.keys.items():
        if name in values:
            continue
        if isinstance(entry, Fields):
            values[name] = build(doc, entry, prefix)
        elif isinstance(entry, Items):
            values[name] = tuple(build(doc, entry.fields, f"{item}.") for item in doc.items(prefix + entry.path))
        else:
            value = doc.value(prefix + entry.path, entry)
            if value is not ABSENT:
                values[name] = value
            elif defaults and name in defaults:
                values[name] = defaults[name]
    try:
        return spec.cls(**values)
    except SettingError as exc:
        why = exc.reason(lambda ref: key_path(spec, ref, prefix) or ref)
        raise _refusal(doc, spec, prefix, exc.field, exc.value, why) from None
    except ValueError as exc:  # not a SettingError: no field to blame, so the message as it is
        raise ScenarioError(f"{doc.file}: {exc}") from None


def _refusal(doc: Document, spec: Fields, prefix: str, field_path: str, value: Any, why: str) -> ScenarioError:
    """``why`` reported against the key of ``field_path`` (its value as the file wrote it)."""
    path = key_path(spec, field_path, prefix)
    if path is None:
        return ScenarioError(f"{doc.file}: {spec.cls.__name__}.{field_path} = {shown(value)}: {why}")
    raw = doc.raw(path)
    if raw is ABSENT:  # a default the file left in place
        return ScenarioError(f"{doc.file}: {path} = {shown(value)} (the default): {why}")
    return doc.fail(path, raw, why)


def read_scenario(file: Path, data: dict, check_plant_spec: bool = True) -> Scenario:
    """The scenario of a parsed file; ``ScenarioError`` naming the key for anything wrong in it."""
    doc = Document(file, data)
    spec = SCENARIO if check_plant_spec else SCENARIO_UNCHECKED_PLANT
    slots = _slots(doc, spec)
    start = build(doc, spec.keys["start"])
    given = {
        "path": file,
        "slots": slots,
        "start": start,
        "nmpc": build(doc, spec.keys["nmpc"], defaults={"max_neighbours": max(len(slots) - 1, 0)}),  # every other UAV
        "origin": build(doc, spec.keys["origin"], defaults={"altitude_m": start.altitude_m}),
    }
    scenario = build(doc, spec, given=given)
    doc.finish()
    return scenario


def _slots(doc: Document, spec: Fields) -> tuple:
    """The slots as listed (``formation.slots_paper_km``) or generated (``formation.shape``), exactly one of them."""
    listed = doc.value(spec.keys["slots"].path, spec.keys["slots"])
    shaped = doc.raw(SHAPE.keys["shape"].path) is not ABSENT
    if listed is not ABSENT and shaped:
        raise ScenarioError(f"{doc.file}: formation.slots_paper_km and formation.shape exclude each other: give one")
    if shaped:
        return build(doc, SHAPE).slots()
    if listed is ABSENT:
        raise ScenarioError(f"{doc.file}: formation.slots_paper_km (or formation.shape, count and spacing_m) is missing")
    return listed
