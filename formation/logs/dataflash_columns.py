"""The messages of one DataFlash type decoded at once, column by column, with numpy.

DFReader builds an index of the log (where each message of each type starts) and reads the
FMT definitions; decoding a million messages into its Python objects is what takes the time.
Here the index and the FMT give a numpy structured type, and every message of a type is cut
out of the file in one gather: the same values DFReader's objects give (a test compares them).
"""

from __future__ import annotations

import numpy as np

__all__ = ["columns"]

_NUMPY_TYPES = {"a": "V64", "b": "i1", "B": "u1", "g": "<f2", "h": "<i2", "H": "<u2", "i": "<i4", "I": "<u4",
                "f": "<f4", "n": "S4", "N": "S16", "Z": "S64", "c": "<i2", "C": "<u2", "e": "<i4", "E": "<u4",
                "L": "<i4", "d": "<f8", "M": "u1", "q": "<i8", "Q": "<u8"}
"""numpy types of DFReader's format characters."""


def columns(log, name: str) -> dict[str, np.ndarray] | None:
    """Every message of type ``name`` at once, column by column, scaled as DFReader scales them (None if none).

    Decoded with numpy from DFReader's index (``DataFlashLog.layout``): the same values as its
    messages give (a test compares them), without a Python object per message. Text columns are
    bytes; a message cut short by the end of the file is left out. None also for a FMT whose
    length contradicts its format.
    """
    layout = log.layout(name)
    if layout is None or any(c not in _NUMPY_TYPES for c in layout.format):
        return None
    try:
        dtype = np.dtype([(column, _NUMPY_TYPES[c]) for column, c in zip(layout.columns, layout.format)])
    except (TypeError, ValueError):  # a damaged FMT's column names
        return None
    if dtype.itemsize != layout.length - 3 or len(set(layout.columns)) != len(layout.columns):
        return None
    data = np.frombuffer(log.buffer(), dtype=np.uint8)
    offsets = np.asarray(layout.offsets, dtype=np.int64)
    offsets = offsets[offsets + layout.length <= len(data)]
    rows = data[offsets[:, None] + np.arange(3, layout.length)].copy().view(dtype).ravel()
    out = {}
    for column, mult in zip(layout.columns, layout.multipliers):
        values = rows[column]
        if mult is None:
            out[column] = values
        else:  # as DFReader scales: dividing by 1e2 or 1e7 rounds better than multiplying by 1e-2 or 1e-7
            out[column] = values / (1 / mult) if 0.0 < mult < 1.0 else values * mult
    return out
