"""Formations for any number of aircraft: arrow, line abreast and grid, with a spacing.

Each generator returns the slots (``SlotOffset``: metres right of and ahead of the reference
point), ordered from the front (the tip of an arrow) backwards, left before right, and
centred so that the reference point is the slots' centroid. Neighbouring slots are
``spacing_m`` apart: in an arrow each row is half a spacing wider on each side and
spacing * sqrt(3) / 2 further back (the paper's arrow: equilateral triangles of 0.5 km).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mission.geometry import SlotOffset
from mission.setting_error import check_choice, check_integer, check_positive

__all__ = ["SHAPES", "FormationShape", "arrow_slots", "line_slots", "grid_slots"]

SHAPES = ("arrow", "line", "grid")


def _centred(points: list[tuple[float, float]]) -> tuple[SlotOffset, ...]:
    """(right, forward) points shifted so that their centroid is the origin."""
    mean_right = sum(r for r, _ in points) / len(points)
    mean_forward = sum(f for _, f in points) / len(points)
    return tuple(SlotOffset(r - mean_right, f - mean_forward) for r, f in points)


def arrow_slots(count: int, spacing_m: float) -> tuple[SlotOffset, ...]:
    """A V: the tip, then per row one slot on each side (left first), each row half a spacing wider."""
    points = [(0.0, 0.0)]
    row = 0
    while len(points) < count:
        row += 1
        back = -row * spacing_m * math.sqrt(3.0) / 2.0
        for side in (-1.0, 1.0):
            if len(points) < count:
                points.append((side * row * spacing_m / 2.0, back))
    return _centred(points)


def line_slots(count: int, spacing_m: float) -> tuple[SlotOffset, ...]:
    """Line abreast, left to right."""
    return _centred([(i * spacing_m, 0.0) for i in range(count)])


def grid_slots(count: int, spacing_m: float) -> tuple[SlotOffset, ...]:
    """Rows of ceil(sqrt(count)) slots, front row first, each row left to right (the last row may be short)."""
    columns = math.ceil(math.sqrt(count))
    return _centred([((i % columns) * spacing_m, -(i // columns) * spacing_m) for i in range(count)])


_GENERATORS = {"arrow": arrow_slots, "line": line_slots, "grid": grid_slots}


@dataclass(frozen=True)
class FormationShape:
    """A generated formation: its shape, how many aircraft, and how far apart neighbouring slots are."""

    shape: str
    """One of ``SHAPES``."""
    count: int
    """Number of aircraft (an integer >= 1)."""
    spacing_m: float
    """Distance between neighbouring slots (> 0)."""

    def __post_init__(self) -> None:
        check_choice(self, "shape", SHAPES)
        check_integer(self, "count", 1)
        check_positive(self, "spacing_m")

    def slots(self) -> tuple[SlotOffset, ...]:
        """The slots, as the shape's generator places them."""
        return _GENERATORS[self.shape](self.count, self.spacing_m)
