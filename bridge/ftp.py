"""MAVLink FTP, answered as a vehicle without files: a NAK, so that ground stations fall back to the parameter
protocol at once instead of waiting for their FTP timeouts."""

from __future__ import annotations

__all__ = ["FTP_NAK", "FTP_ERR_FILE_NOT_FOUND", "FTP_ERR_UNKNOWN_COMMAND", "ftp_nak"]

FTP_NAK = 129
"""MAVLink FTP opcode of a negative answer."""
FTP_ERR_FILE_NOT_FOUND = 10
FTP_ERR_UNKNOWN_COMMAND = 7
_FTP_FILE_OPCODES = {3, 4, 6, 7, 8, 9}  # ListDirectory, OpenFileRO, CreateFile, WriteFile, RemoveFile, CreateDirectory


def ftp_nak(request: bytes) -> list[int] | None:
    """The 251-byte FTP payload that NAKs ``request`` (None if it is shorter than the FTP header).

    Header: seq (2 bytes), session, opcode, size, req_opcode, burst_complete, padding, offset
    (4 bytes), then data. The answer's seq is the request's plus one; its data is one error
    byte: FileNotFound for a file or directory operation, UnknownCommand for anything else.
    """
    if len(request) < 12:
        return None
    seq = (request[0] | (request[1] << 8)) + 1
    opcode = request[3]
    error = FTP_ERR_FILE_NOT_FOUND if opcode in _FTP_FILE_OPCODES else FTP_ERR_UNKNOWN_COMMAND
    reply = [seq & 0xFF, (seq >> 8) & 0xFF, request[2], FTP_NAK, 1, opcode, 0, 0, 0, 0, 0, 0, error]
    return reply + [0] * (251 - len(reply))
