"""One vehicle's MAVLink endpoint over UDP: frames in, frames out, a .tlog of both.

The endpoint sends to ``udp:127.0.0.1:PORT`` from its own socket, as ArduPilot SITL's
``--out`` does: a client listens on PORT (``mavproxy.py --master=udp:127.0.0.1:PORT``,
``mavutil.mavlink_connection("udpin:127.0.0.1:PORT")``) and replies to the address the
frames came from. Anything received is decoded by the endpoint's own codec; bytes that
are not MAVLink, frames with a bad CRC, and frames refused by signing are counted, never
raised. Frames go out gathered into datagrams of whole frames (``bridge.datagrams``): what
one call sends, or in lockstep what a control period sent, once the world flushes it.

A client that sends to the vehicle from another address (a ``udpout:`` client, a second
ground station) is answered there too: the endpoint sends to the client port and to up to
``MAX_PEERS`` such senders, the newest replacing the oldest, as ArduPilot answers the address
its frames came from. Only senders of intact MAVLink frames count.

A pass reads at most ``MAX_DATAGRAMS_PER_PASS`` datagrams, so that a flood on one vehicle's
port cannot hold the world's loop (heartbeats sent as fast as possible to one vehicle once
kept every other vehicle silent for 5 s). What the flood leaves waiting is read on later
passes; what the kernel drops because the socket's buffer is full is counted
(``LinkCounters.datagrams_dropped``, from Linux's SO_RXQ_OVFL; 0 where it is not offered).
"""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass, field
from pathlib import Path

from bridge.datagrams import datagrams
from bridge.streams import TCP_CHANNEL, UDP_CHANNEL
from bridge.tcp_server import TcpServer
from bridge.telemetry import sim_unix_us
from bridge.vehicle import SimulatedPlane
from mavlink.dialect import mavlink, reset_parser
from mavlink.signing import refusal_reason
from mavlink.tlog import TlogWriter

__all__ = ["LinkCounters", "UdpEndpoint", "MAX_DATAGRAMS_PER_PASS", "MAX_PEERS"]

_MAX_DATAGRAM = 65535
MAX_DATAGRAMS_PER_PASS = 64
"""Datagrams one ``receive`` call reads at most; the rest wait for the next pass."""
MAX_PEERS = 4
"""Senders (besides the client port) that the endpoint answers at most."""
_SO_RXQ_OVFL = getattr(socket, "SO_RXQ_OVFL", 40)  # Linux: the kernel's count of datagrams dropped on this socket


@dataclass
class LinkCounters:
    """What crossed the link, and what was refused or lost on it."""

    datagrams_in: int = 0
    bytes_in: int = 0
    frames_in: int = 0
    frames_out: int = 0
    bad_data: int = 0
    """Byte runs that were not a MAVLink frame, or frames with a bad CRC or length."""
    unknown_messages: int = 0
    refused: dict = field(default_factory=lambda: {"unsigned": 0, "bad_signature": 0, "replay": 0})
    send_errors: int = 0
    """Datagrams the socket refused to send (to the client port or a peer)."""
    datagrams_dropped: int = 0
    """Datagrams the kernel dropped because the receive buffer was full (a flood)."""
    capped_passes: int = 0
    """Passes that read ``MAX_DATAGRAMS_PER_PASS`` datagrams and stopped there (more may have been waiting)."""


class UdpEndpoint:
    """Vehicle ``plane`` on the wire: bound to ``bind_port``, sending to ``client_port`` (on loopback by default)."""

    def __init__(self, plane: SimulatedPlane, *, client_port: int, bind_port: int = 0, host: str = "127.0.0.1",
                 tlog_path: Path | None = None, signing_key: bytes | None = None, tcp_port: int | None = None,
                 bind_host: str | None = None) -> None:
        """``host``: where the vehicle sends (its client); ``bind_host``: the address its UDP socket and TCP server
        are bound to (``host`` if None; ``0.0.0.0`` for every interface)."""
        self.plane = plane
        self.codec = plane.codec
        self.signing_key = signing_key
        self.counters = LinkCounters()
        self.client = (host, client_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        bind_host = host if bind_host is None else bind_host
        try:
            self.sock.bind((bind_host, bind_port))
        except OSError as exc:
            self.sock.close()
            raise OSError(f"vehicle {plane.system_id}: cannot bind udp {bind_host}:{bind_port}: {exc.strerror}") from None
        self.sock.setblocking(False)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, _SO_RXQ_OVFL, 1)
            self._ancillary = socket.CMSG_SPACE(4)
        except OSError:  # not Linux: drops are not counted
            self._ancillary = 0
        try:
            self.tcp = TcpServer(tcp_port, system_id=plane.system_id, host=bind_host, signing_key=signing_key) \
                if tcp_port is not None else None
        except OSError:
            self.sock.close()
            raise
        self.tlog = TlogWriter(tlog_path) if tlog_path is not None else None
        self.peers: list[tuple[str, int]] = []
        """Other addresses that sent the vehicle MAVLink, answered besides the client port (newest last)."""
        self._held = False
        self._udp_out: list[bytes] = []
        self._tcp_out: list[bytes] = []
        self._next_seq = {UDP_CHANNEL: 0, TCP_CHANNEL: 0}
        """The sequence number of each channel's next frame (``_framed``)."""

    @property
    def address(self) -> str:
        """Where the vehicle sends to, as a mavutil URL (``udp:HOST:PORT``)."""
        return f"udp:{self.client[0]}:{self.client[1]}"

    @property
    def local_port(self) -> int:
        """The port the vehicle sends from (and receives on)."""
        return self.sock.getsockname()[1]

    def fileno(self) -> int:
        """The socket's file descriptor, for ``select``."""
        return self.sock.fileno()

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels that have somebody to send to: UDP always (its client port), TCP while a client is on."""
        return (UDP_CHANNEL, TCP_CHANNEL) if self.tcp is not None and self.tcp.clients else (UDP_CHANNEL,)

    def send(self, messages: list, now_s: float, channels: frozenset | None = None) -> None:
        """Pack ``messages`` (None entries skipped) for ``channels`` (None: every one), log each frame to the tlog at
        simulated ``now_s``, and send them, gathered into datagrams, unless the endpoint is held (``hold``)."""
        udp, tcp = self._udp_out, self._tcp_out
        tcp_on = self.tcp is not None and bool(self.tcp.clients)
        for msg in messages:
            if msg is None:
                continue
            frame = None
            if channels is None or UDP_CHANNEL in channels:
                frame = self._framed(msg, UDP_CHANNEL)
                udp.append(frame)
            if tcp_on and (channels is None or TCP_CHANNEL in channels):
                tcp_frame = self._framed(msg, TCP_CHANNEL)
                tcp.append(tcp_frame)
                frame = frame or tcp_frame
            if frame is None:
                continue
            self.counters.frames_out += 1
            if self.tlog is not None:
                self.tlog.write(sim_unix_us(now_s), frame)
        if not self._held:
            self.flush()

    def _framed(self, msg, channel: str) -> bytes:
        """``msg`` packed as the next frame of ``channel``: each channel numbers its frames 0..255 and round again,
        as ArduPilot's MAVLink channels do (a receiver counts the gaps as lost frames)."""
        codec = self.codec
        codec.seq = self._next_seq[channel]
        frame = msg.pack(codec)
        self._next_seq[channel] = (codec.seq + 1) % 256
        return frame

    def send_streamed(self, pairs: list, now_s: float) -> None:
        """Send each (message, channels) of ``pairs`` (``SimulatedPlane.telemetry_by_channel``) on its channels."""
        held = self._held
        self._held = True
        try:
            for msg, channels in pairs:
                self.send([msg], now_s, channels)
        finally:
            self._held = held
        if not held:
            self.flush()

    def hold(self) -> None:
        """Keep what is sent until ``flush``: in lockstep, a control period's telemetry goes out at its boundary, in
        as few datagrams as it fills (the same frames, in the same order, each logged at its own simulated time)."""
        self._held = True

    def flush(self) -> None:
        """Send what was kept: the UDP frames as datagrams (``bridge.datagrams``) to the client port and the peers, the
        TCP frames in one write to every TCP client; then stop holding."""
        self._held = False
        if self._udp_out:
            for datagram in datagrams(self._udp_out):
                try:
                    self.sock.sendto(datagram, self.client)
                except OSError:
                    self.counters.send_errors += 1
                    continue
                for peer in self.peers:
                    try:
                        self.sock.sendto(datagram, peer)
                    except OSError:  # a peer that went away: the network's loss
                        self.counters.send_errors += 1
            self._udp_out.clear()
        if self._tcp_out:
            if self.tcp is not None:
                self.tcp.send(b"".join(self._tcp_out))
            self._tcp_out.clear()

    def receive(self, now_s: float) -> int:
        """Read and handle the waiting datagrams, at most ``MAX_DATAGRAMS_PER_PASS``; returns frames decoded."""
        decoded = 0
        for _ in range(MAX_DATAGRAMS_PER_PASS):
            try:
                data, ancillary, _, sender = self.sock.recvmsg(_MAX_DATAGRAM, self._ancillary)
            except (BlockingIOError, InterruptedError):
                return decoded
            except OSError:  # e.g. ICMP port unreachable reported on a later recv: nothing to read
                return decoded
            for level, kind, value in ancillary:
                if level == socket.SOL_SOCKET and kind == _SO_RXQ_OVFL and len(value) >= 4:
                    self.counters.datagrams_dropped = struct.unpack("I", value[:4])[0]
            self.counters.datagrams_in += 1
            self.counters.bytes_in += len(data)
            frames = self._handle_bytes(data, now_s)  # the UDP channel
            if frames:
                self._answer_there(sender)
            decoded += frames
        self.counters.capped_passes += 1
        return decoded

    def _answer_there(self, sender) -> None:
        """Remember ``sender`` (an address that sent intact MAVLink) as a peer, unless it is the client port."""
        if sender is None or tuple(sender[:2]) == self.client or tuple(sender[:2]) in self.peers:
            return
        self.peers.append(tuple(sender[:2]))
        del self.peers[:-MAX_PEERS]

    def receive_tcp(self, now_s: float) -> int:
        """Accept TCP clients and handle what they sent (frames may span reads); returns frames decoded."""
        if self.tcp is None:
            return 0
        decoded = 0
        for parser, data in self.tcp.poll():
            self.counters.bytes_in += len(data)
            try:
                messages = parser.parse_buffer(data) or []
            except Exception:  # as for datagrams: malformed input is counted, the stream goes on
                self.counters.bad_data += 1
                reset_parser(parser)
                continue
            decoded += self._handle_messages(messages, now_s, TCP_CHANNEL)
        return decoded

    def _handle_bytes(self, data: bytes, now_s: float) -> int:
        """Decode one datagram. A frame never spans datagrams, so a truncated tail is dropped, counted."""
        try:
            messages = self.codec.parse_buffer(data) or []
        except Exception:  # pymavlink raises on some malformed input even when parsing robustly
            self.counters.bad_data += 1
            reset_parser(self.codec)
            return 0
        if self.codec.buf_len() > 0:
            self.counters.bad_data += 1  # the datagram ended inside a frame
        reset_parser(self.codec)
        return self._handle_messages(messages, now_s)

    def _handle_messages(self, messages: list, now_s: float, channel: str = UDP_CHANNEL) -> int:
        """Count, log and hand to the vehicle the decoded ``messages`` (come in on ``channel``), sending its replies;
        returns how many it took."""
        decoded = 0
        for msg in messages:
            if isinstance(msg, mavlink.MAVLink_bad_data):
                if msg.reason == "Invalid signature":
                    self.counters.refused[refusal_reason(bytes(msg.data), self.signing_key)] += 1
                else:
                    self.counters.bad_data += 1
                continue
            if isinstance(msg, mavlink.MAVLink_unknown):
                self.counters.unknown_messages += 1
                continue
            decoded += 1
            self.counters.frames_in += 1
            if self.tlog is not None:
                self.tlog.write(sim_unix_us(now_s), bytes(msg.get_msgbuf()))
            try:
                replies = self.plane.handle(msg, now_s, channel)
            except (ValueError, TypeError, OverflowError):  # a field no handler could use
                self.plane.counters.invalid_fields += 1
                replies = []
            self.send(replies, now_s)
        return decoded

    def close(self) -> None:
        """Close the sockets and the tlog."""
        self.sock.close()
        if self.tcp is not None:
            self.tcp.close()
        if self.tlog is not None:
            self.tlog.close()
