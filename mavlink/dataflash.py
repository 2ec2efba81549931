"""ArduPilot DataFlash logs (``.bin``), opened with pymavlink's DFReader behind one small interface.

DFReader prints what it finds wrong (bad headers, skipped bytes) to stdout and stderr, and
raises whatever a damaged file provokes. Here its chatter is captured and every failure becomes
``DataFlashError``, whose message names the file.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

__all__ = ["DataFlashError", "DataFlashLog", "TypeLayout", "open_dataflash"]


class DataFlashError(ValueError):
    """A DataFlash file that DFReader could not read (its message names the file and the cause)."""


@dataclass(frozen=True)
class TypeLayout:
    """How the messages of one type lie in a DataFlash file, from DFReader's index and the log's FMT."""

    name: str
    columns: list
    format: str
    """DFReader's format characters, one per column (``Q`` uint64, ``L`` degE7 int32, ``c`` centi int16, ...)."""
    length: int
    """Bytes of one message, its 3-byte header (A3 95 type) included."""
    multipliers: list
    """DFReader's scale of each column (None: as stored): 0.01 for ``c``, 1e-7 for ``L``, ..."""
    offsets: list
    """Where each message of the type starts in the file (at its header)."""


class DataFlashLog:
    """An open DataFlash log: its messages of chosen types in file order, and what its index counted."""

    def __init__(self, path: Path, reader) -> None:
        self.path = path
        self._reader = reader

    def messages(self, types: list[str] | None = None) -> Iterator:
        """The messages (DFReader's DFMessage: ``get_type()``, fields as attributes, scaled by FMT) of ``types``,
        from the start of the log.

        Raises DataFlashError if the body is damaged beyond DFReader's resynchronisation.
        """
        chatter = io.StringIO()
        self._reader.rewind()
        while True:
            try:
                with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
                    m = self._reader.recv_msg() if types is None else self._reader.recv_match(type=types)
            except Exception as exc:  # noqa: BLE001 - DFReader raises anything on a damaged body
                raise DataFlashError(f"{self.path}: DataFlash log damaged beyond reading ({type(exc).__name__}: "
                                     f"{exc})") from None
            if m is None:
                return
            chatter.seek(0)
            chatter.truncate()
            yield m

    def layout(self, name: str) -> "TypeLayout | None":
        """Where the messages of type ``name`` lie in ``buffer()`` and how they are laid out (None if none)."""
        type_id = self._reader.name_to_id.get(name)
        if type_id is None or not self._reader.offsets[type_id]:
            return None
        fmt = self._reader.formats[type_id]
        return TypeLayout(name, list(fmt.columns), fmt.format, fmt.len, list(fmt.msg_mults), self._reader.offsets[type_id])

    def buffer(self):
        """The whole file, as a read-only buffer (DFReader's memory map)."""
        return self._reader.data_map

    def counts(self) -> dict[str, int]:
        """Messages of each type in the file, by name, as DFReader's index counted them."""
        names = {t: f.name for t, f in self._reader.formats.items()}
        return {names[t]: n for t, n in enumerate(self._reader.counts) if n and t in names}

    def size_bytes(self) -> int:
        """The file's size."""
        return self._reader.data_len

    def indexed_bytes(self) -> int:
        """Bytes that belong to messages the index found (the rest was no message)."""
        formats = self._reader.formats
        return sum(n * formats[t].len for t, n in enumerate(self._reader.counts) if n and t in formats)

    def close(self) -> None:
        """Close the file."""
        self._reader.filehandle.close()

    def __enter__(self) -> "DataFlashLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_dataflash(path: Path) -> DataFlashLog:
    """The DataFlash log ``path``, indexed; DataFlashError if DFReader cannot read it."""
    from pymavlink import DFReader

    chatter = io.StringIO()
    try:
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            reader = DFReader.DFReader_binary(str(path), zero_time_base=False)
    except Exception as exc:  # noqa: BLE001 - DFReader raises anything on a damaged index
        raise DataFlashError(f"{path}: not a readable DataFlash log ({type(exc).__name__}: {exc})") from None
    return DataFlashLog(Path(path), reader)
