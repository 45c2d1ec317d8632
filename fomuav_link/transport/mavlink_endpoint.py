"""A small UDP MAVLink 2 endpoint with a peer table: one socket, one system/component id.

Used by the SITL vehicles (a vehicle binds ``host:base_port + i`` and answers whoever writes to
it) and by controller processes (bind an ephemeral port and name the vehicle as a ``remote``).

API (everything non-blocking; wait with :meth:`MavlinkEndpoint.wait` or ``select`` on
:meth:`~MavlinkEndpoint.fileno`)::

    ep = MavlinkEndpoint(system_id=1, component_id=1, bind=("127.0.0.1", 14540),
                         remotes=[("127.0.0.1", 14550)], peer_timeout=5.0,
                         signing_key=None, tlog=TlogWriter(path), clock_us=None)
    with ep:                                   # open(): socket bound, tlog opened
        for r in ep.receive():                 # drain the socket -> list[Received]
            r.name, r.msg, r.sysid, r.compid, r.addr, r.signed
        ep.send(ep.mav.heartbeat_encode(...))  # any pymavlink message, to every destination
        ep.send_hot(MSG_LOCAL_POSITION_NED, (ms, x, y, z, vx, vy, vz))   # fast path
        ep.send_frames([ep.pack_hot(...), ep.pack(msg)])   # several frames, one datagram
        ep.rejected                            # Counter: reason -> datagrams/frames dropped

Receiving, per datagram: frames are cut (:func:`~fomuav_link.transport.mavlink_codec.split_frames`),
each frame's message id must be in the dialect (``common``) and its CRC must match; a frame that
passes is appended to the tlog (timestamp from ``clock_us``; the datagram's frames in one
``os.write``, in order), then, with signing on, must be
signed with the key and carry a timestamp newer than the last one of its stream (link id,
system, component); then it is decoded (hot messages by the fast codec into named tuples with
pymavlink's field names, everything else by pymavlink) and its sender becomes a peer. Anything
else is dropped and counted in ``rejected`` under one of :data:`REJECT_REASONS`:

    malformed           bytes that are not a MAVLink frame (or a payload pymavlink cannot unpack)
    truncated           a frame shorter than its header says
    incompatible_flags  MAVLink 2 incompat flags we do not know
    empty_payload       a frame with no payload (MAVLink 2 keeps at least one byte, no MAVLink 1
                        message is empty; mavutil loses its place in a tlog that holds one)
    unknown_message     a message id not in the dialect
    bad_crc             checksum mismatch
    unsigned            an unsigned frame while signing is on
    bad_signature       a signature that does not match the key
    replayed            a signature timestamp not newer than its stream's last one (or, for a
                        new stream, more than 60 s older than our clock, as the MAVLink spec says)
    future_timestamp    a signature timestamp more than :data:`FUTURE_TOLERANCE_S` ahead of our
                        clock: refused *without* advancing the stream, so a key holder whose clock
                        is ahead cannot lock the real stream out

With ``signing_state`` (a file; the emulator keeps one per vehicle in its log directory) the
last timestamp of every signed stream is saved (:meth:`MavlinkEndpoint.save_signing_state`, at
most once a second, and at close) and loaded at open: a restarted vehicle refuses frames
captured before the restart (their stamps are not newer than their stream's), instead of
accepting anything up to 60 s old on a "new" stream.

Valid frames (CRC good) refused by signing are also counted per sender in ``refused_from``
(``(address, message kind, reason) -> count``, kinds of :mod:`.message_kinds`, at most :data:`MAX_TRACKED` keys; the rest in
``refused_untracked``), so that a run can name who tried what.

Sending: ``send`` packs a pymavlink message with this endpoint's sequence number (and signs it
when a key is set); ``send_hot`` uses the hand-written codec (byte-identical, unsigned) unless
signing is on, then the same bytes signed by :func:`~fomuav_link.transport.mavlink_codec.sign_frame`
(what pymavlink sends). Every packet sent is written once to the tlog and sent to every
destination: the live peers (addresses that sent a valid frame within ``peer_timeout`` s; call
:meth:`expire_peers` now and then) and the fixed ``remotes`` (``--out`` endpoints, or the
vehicle a controller talks to), or only to ``to=`` when given.
"""

from __future__ import annotations

import hashlib
import json
import os
import select
import socket
import struct
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

from ..errors import ConfigError, TransportError
from . import mavlink_codec as codec
from .message_kinds import frame_kind
from .safe_io import write_text
from .tlog import TlogWriter

__all__ = [
    "REJECT_REASONS",
    "FUTURE_TOLERANCE_S",
    "MAX_TRACKED",
    "Received",
    "MavlinkEndpoint",
    "parse_udp_url",
    "signing_timestamp_now",
]

REJECT_REASONS = (
    codec.REASON_MALFORMED,
    codec.REASON_TRUNCATED,
    codec.REASON_INCOMPATIBLE,
    "empty_payload",
    "unknown_message",
    "bad_crc",
    "unsigned",
    "bad_signature",
    "replayed",
    "future_timestamp",
)

#: how far (s) a signature timestamp may run ahead of our clock before it is refused
FUTURE_TOLERANCE_S = 10.0
#: keys kept in the per-sender counters (``refused_from``, ``peers_seen``); more are only counted
MAX_TRACKED = 256
_SIGNING_REASONS = frozenset(("unsigned", "bad_signature", "replayed", "future_timestamp"))

_CRC_EXTRA = {mid: cls.crc_extra for mid, cls in mavlink2.mavlink_map.items()}
_SIG_TS = struct.Struct("<IH")
_SIGNING_EPOCH = 1_420_070_400  # 2015-01-01T00:00:00Z, MAVLink signing timestamps count 10 us from here
Address = tuple[str, int]


def signing_timestamp_now() -> int:
    """The current MAVLink signing timestamp: units of 10 us since 2015-01-01 UTC."""
    return int((time.time() - _SIGNING_EPOCH) * 100_000)


def parse_udp_url(url: str) -> Address:
    """``udp:HOST:PORT`` (or ``udpout:``/``HOST:PORT``) -> ``(host, port)``; ConfigError names it."""
    text = url
    for prefix in ("udpout:", "udp:"):
        if text.startswith(prefix):
            text = text[len(prefix) :]
            break
    host, sep, port = text.rpartition(":")
    if not sep or not host or ":" in host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--out: expected udp:HOST:PORT, got {url!r}")
    return host, int(port)


def _count_bounded(counter: Counter, key, owner: MavlinkEndpoint) -> None:
    """``counter[key] += 1`` if ``key`` is known or there is room (MAX_TRACKED keys), else
    ``owner.untracked += 1``: per-sender counters stay bounded whatever the senders do."""
    if key in counter or len(counter) < MAX_TRACKED:
        counter[key] += 1
    else:
        owner.untracked += 1


@dataclass(frozen=True, slots=True)
class Received:
    """One accepted message: ``msg`` (a codec named tuple or a pymavlink message; both have the
    pymavlink field names and ``get_type()``), its ``name``/``msg_id``, the sender's ``sysid``/
    ``compid``, the UDP ``addr`` it came from, whether it was ``signed``, and the ``raw`` frame."""

    msg: object
    msg_id: int
    name: str
    sysid: int
    compid: int
    addr: Address
    signed: bool
    raw: bytes


class MavlinkEndpoint:
    """One UDP socket speaking MAVLink 2 as ``system_id``/``component_id``.

    Parameters: ``bind`` (host, port) to listen on (``None``: an ephemeral port on the first
    remote's host or 127.0.0.1); ``remotes`` fixed destinations that always get what is sent;
    ``peer_timeout`` s after which a silent peer is dropped; ``signing_key`` 32 bytes (or None);
    ``link_id`` of our signed stream; ``tlog`` a :class:`TlogWriter` (opened/closed with the
    endpoint) or None; ``clock_us`` a callable giving the tlog timestamp in us (default: wall
    clock); ``rcvbuf`` the socket receive buffer requested, bytes; ``max_peers`` live peers at
    most (a new address beyond them gets nothing sent and is counted in ``peers_refused``: one
    HEARTBEAT from each of thousands of spoofed addresses cannot multiply the telemetry). No I/O
    before :meth:`open`.
    """

    def __init__(
        self,
        system_id: int,
        component_id: int = 1,
        *,
        bind: Address | None = None,
        remotes: Iterable[Address] = (),
        peer_timeout: float = 5.0,
        signing_key: bytes | None = None,
        link_id: int = 0,
        tlog: TlogWriter | None = None,
        clock_us: Callable[[], int] | None = None,
        rcvbuf: int = 1 << 21,
        log_unsent: bool = False,
        max_peers: int = 16,
        signing_state: str | os.PathLike | None = None,
    ):
        if not 1 <= system_id <= 255:
            raise ConfigError(f"system_id must be 1..255, got {system_id}")
        if not 0 <= component_id <= 255:
            raise ConfigError(f"component_id must be 0..255, got {component_id}")
        if signing_key is not None and len(signing_key) != 32:
            raise ConfigError(f"signing_key must be 32 bytes, got {len(signing_key)}")
        if peer_timeout <= 0:
            raise ConfigError(f"peer_timeout must be > 0 s, got {peer_timeout}")
        if max_peers < 1:
            raise ConfigError(f"max_peers must be >= 1, got {max_peers}")
        self.max_peers = int(max_peers)
        self.signing_state = Path(signing_state) if signing_state is not None and signing_key is not None else None
        self._saved_streams: dict[tuple[int, int, int], int] = {}
        self.system_id = system_id
        self.component_id = component_id
        self.bind_address = bind
        self.remotes: tuple[Address, ...] = tuple(remotes)
        self.peer_timeout = float(peer_timeout)
        self.signing_key = signing_key
        self.tlog = tlog
        self.clock_us = clock_us or (lambda: time.time_ns() // 1000)
        self.rcvbuf = rcvbuf
        #: log what is sent even when nobody listens (a vehicle whose tlog must be complete)
        self.log_unsent = log_unsent
        #: pymavlink protocol object: use its ``*_encode`` methods to build messages to :meth:`send`.
        self.mav = mavlink2.MAVLink(None, system_id, component_id)
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.link_id = link_id
            self.mav.signing.sign_outgoing = True
        self._decoder = mavlink2.MAVLink(None, 0, 0)  # no key: signatures are checked here
        self._sock: socket.socket | None = None
        self._peers: dict[Address, float] = {}
        self._dests: tuple[Address, ...] = self.remotes
        self._full: set[Address] = set()  # peers promoted to every-step telemetry (promote())
        self._full_dests: tuple[Address, ...] = self.remotes
        self._streams: dict[tuple[int, int, int], int] = {}
        self.seq = 0
        #: reason -> count of dropped datagrams/frames (see the module docstring).
        self.rejected: Counter[str] = Counter()
        #: addresses that were peers -> number of accepted frames from them (MAX_TRACKED keys).
        self.peers_seen: Counter[Address] = Counter()
        self.peers_dropped = 0
        #: new peers turned away because ``max_peers`` were live
        self.peers_refused = 0
        #: (address, message kind, reason) -> frames refused by signing (MAX_TRACKED keys)
        self.refused_from: Counter[tuple[Address, str, str]] = Counter()
        #: counts that did not fit in ``peers_seen`` / ``refused_from``
        self.untracked = 0
        self.frames_in = 0
        #: frames passed over by ``receive(only=...)``.
        self.skipped = 0
        self.frames_out = 0
        self.send_errors = 0

    # ----------------------------------------------------------------- life cycle

    def open(self) -> MavlinkEndpoint:
        """Bind the socket (non-blocking) and open the tlog."""
        if self._sock is not None:
            return self
        host = self.bind_address[0] if self.bind_address else (self.remotes[0][0] if self.remotes else "127.0.0.1")
        port = self.bind_address[1] if self.bind_address else 0
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.rcvbuf)
            sock.bind((host, port))
        except OSError as exc:
            sock.close()
            raise TransportError(f"cannot bind MAVLink UDP endpoint {host}:{port}: {exc}") from None
        sock.setblocking(False)
        self._sock = sock
        if self.signing_key is not None:
            self.mav.signing.timestamp = max(signing_timestamp_now(), self._load_signing_state() + 1)
        if self.tlog is not None:
            self.tlog.open()
        return self

    def _load_signing_state(self) -> int:
        """Streams' last timestamps from ``signing_state`` (if it exists); our last outgoing one."""
        if self.signing_state is None or not self.signing_state.exists():
            return 0
        try:
            data = json.loads(self.signing_state.read_text())
            self._streams = {(int(a), int(b), int(c)): int(ts) for a, b, c, ts in data["streams"]}
            out = int(data["outgoing"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise TransportError(f"signing state {self.signing_state} unreadable: {exc}") from None
        self._saved_streams = dict(self._streams)
        return out

    def save_signing_state(self) -> None:
        """Write the streams' last timestamps to ``signing_state`` if they changed (OutputError
        naming the file when it cannot be written)."""
        if self.signing_state is None or self._streams == self._saved_streams:
            return
        rows = [[*key, ts] for key, ts in sorted(self._streams.items())]
        write_text(self.signing_state, json.dumps({"streams": rows, "outgoing": self.mav.signing.timestamp}) + "\n")
        self._saved_streams = dict(self._streams)

    def close(self) -> None:
        """Close the socket and the tlog (idempotent); save the signing state."""
        if self._sock is not None:
            self.save_signing_state()
            self._sock.close()
            self._sock = None
        if self.tlog is not None:
            self.tlog.close()

    def __enter__(self) -> MavlinkEndpoint:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def fileno(self) -> int:
        return self._require().fileno()

    @property
    def address(self) -> Address:
        """The bound (host, port)."""
        return self._require().getsockname()

    def _require(self) -> socket.socket:
        if self._sock is None:
            raise TransportError("MAVLink endpoint is not open (call open() or use it in a with block)")
        return self._sock

    # ----------------------------------------------------------------- peers

    @property
    def peers(self) -> tuple[Address, ...]:
        """Live peers (addresses that sent a valid frame within ``peer_timeout``)."""
        return tuple(self._peers)

    @property
    def destinations(self) -> tuple[Address, ...]:
        """Where :meth:`send` goes: the remotes, then the live peers."""
        return self._dests

    def expire_peers(self, now: float | None = None) -> list[Address]:
        """Drop peers silent for ``peer_timeout`` s (monotonic clock); returns the dropped ones."""
        now = time.monotonic() if now is None else now
        gone = [a for a, seen in self._peers.items() if now - seen > self.peer_timeout]
        for a in gone:
            del self._peers[a]
            self._full.discard(a)
        if gone:
            self.peers_dropped += len(gone)
            self._rebuild_dests()
        return gone

    def _touch(self, addr: Address, now: float) -> None:
        if addr in self._peers:
            self._peers[addr] = now
            self.peers_seen[addr] += 1
            return
        if len(self._peers) >= self.max_peers:
            self.peers_refused += 1  # over the cap: its frames are read, it gets nothing back
            return
        self._peers[addr] = now
        _count_bounded(self.peers_seen, addr, self)
        self._rebuild_dests()

    def _rebuild_dests(self) -> None:
        self._dests = self.remotes + tuple(a for a in self._peers if a not in self.remotes)
        self._full_dests = self.remotes + tuple(a for a in self._dests if a in self._full and a not in self.remotes)

    def promote(self, addr: Address) -> None:
        """Give live peer ``addr`` every frame of :meth:`send_frames` (``everyone=False`` too):
        for a peer that acts on the vehicle (its controller, a client that set a stream rate)."""
        if addr in self._peers and addr not in self._full:
            self._full.add(addr)
            self._rebuild_dests()

    # ----------------------------------------------------------------- receiving

    def wait(self, timeout: float | None) -> bool:
        """Block up to ``timeout`` s (None: forever) until a datagram is readable."""
        r, _, _ = select.select([self._require()], [], [], timeout)
        return bool(r)

    def receive(
        self, max_datagrams: int = 512, now: float | None = None, only: frozenset[int] | None = None
    ) -> list[Received]:
        """Read every datagram waiting (at most ``max_datagrams``) and return the accepted messages.

        ``only``: message ids this caller reads; frames of other ids are passed over without a
        CRC check, decoding or logging (counted in ``skipped``) -- for a client that reads a few
        messages of a stream (a controller reading its telemetry), never for a vehicle."""
        sock = self._require()
        now = time.monotonic() if now is None else now
        out: list[Received] = []
        for _ in range(max_datagrams):
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP errors surfaced on some platforms: not a datagram
                self.rejected["socket_error"] += 1
                break
            out.extend(self.feed(data, addr, now, only))
        return out

    def reject(self, reason: str, n: int = 1) -> None:
        """Count ``n`` dropped messages under ``reason`` (applications add their own reasons)."""
        self.rejected[reason] += n

    def feed(
        self, datagram: bytes, addr: Address, now: float | None = None, only: frozenset[int] | None = None
    ) -> list[Received]:
        """Decode one datagram from ``addr`` (no socket involved): the accepted messages
        (``only``: see :meth:`receive`)."""
        frames, error = codec.split_frames(datagram)
        if error is not None:
            self.rejected[error] += 1
        out = []
        logged: list[bytes] = []
        for frame in frames:
            if only is not None and frame.msg_id not in only:
                self.skipped += 1
                continue
            r = self._accept(frame, addr, logged)
            if r is not None:
                out.append(r)
        if logged and self.tlog is not None:  # the datagram's frames in one os.write, in order
            self.tlog.write_many(self.clock_us(), logged)
        if out:
            self._touch(addr, time.monotonic() if now is None else now)
        return out

    def _accept(self, frame: codec.Frame, addr: Address, logged: list[bytes]) -> Received | None:
        if not frame.payload:  # MAVLink 2 keeps at least one byte; no MAVLink 1 message is empty
            self.rejected["empty_payload"] += 1
            return None
        crc_extra = _CRC_EXTRA.get(frame.msg_id)
        if crc_extra is None:
            self.rejected["unknown_message"] += 1
            return None
        if not codec.crc_ok(frame, crc_extra):
            self.rejected["bad_crc"] += 1
            return None
        logged.append(frame.raw)  # valid frames go to the tlog, refused by signing or not
        if self.signing_key is not None:
            reason = self._signature_problem(frame)
            if reason is not None:
                self.rejected[reason] += 1
                kind = frame_kind(frame.msg_id, mavlink2.mavlink_map[frame.msg_id].msgname, frame.payload)
                _count_bounded(self.refused_from, (addr, kind, reason), self)
                return None
        msg = codec.decode_hot(frame) if frame.version == 2 else None
        if msg is None:
            try:
                msg = self._decoder.decode(bytearray(frame.raw))
            except Exception:  # pymavlink raises MAVError or struct.error on unpackable payloads
                self.rejected[codec.REASON_MALFORMED] += 1
                return None
            name = msg.get_type()
        else:
            name = msg.MSG_NAME
        self.frames_in += 1
        return Received(msg, frame.msg_id, name, frame.sysid, frame.compid, addr, frame.signed, frame.raw)

    def _signature_problem(self, frame: codec.Frame) -> str | None:
        """Why a frame fails signing (a reason of :data:`REJECT_REASONS`), or None if it passes."""
        if not frame.signed:
            return "unsigned"
        raw = frame.raw
        if hashlib.sha256(self.signing_key + raw[:-6]).digest()[:6] != raw[-6:]:
            return "bad_signature"
        lo, hi = _SIG_TS.unpack_from(raw, len(raw) - 12)
        ts = lo | (hi << 32)
        now = signing_timestamp_now()
        if ts > now + int(FUTURE_TOLERANCE_S * 100_000):
            return "future_timestamp"  # the stream's last timestamp is left as it was
        key = (raw[-13], frame.sysid, frame.compid)
        last = self._streams.get(key)
        if (last is not None and ts <= last) or (last is None and ts + 6_000_000 < now):
            return "replayed"
        self._streams[key] = ts
        return None

    # ----------------------------------------------------------------- sending

    def pack(self, msg) -> bytes:
        """Bytes of pymavlink message ``msg`` with our next sequence number (signed if keyed)."""
        self.mav.seq = self.seq
        buf = msg.pack(self.mav)
        self.seq = (self.seq + 1) & 0xFF
        return bytes(buf)

    def pack_hot(self, msg_id: int, values) -> bytes:
        """Bytes of hot message ``msg_id`` (values in XML field order): the fast codec, signed
        with the key when there is one (the bytes pymavlink would send)."""
        buf = codec.encode(msg_id, self.seq, self.system_id, self.component_id, values)
        self.seq = (self.seq + 1) & 0xFF
        if self.signing_key is not None:
            sig = self.mav.signing
            buf = codec.sign_frame(
                buf, codec.HOT_MESSAGES[msg_id].crc_extra, self.signing_key, sig.link_id, sig.timestamp
            )
            sig.timestamp += 1
        return buf

    def send(self, msg, to: Address | None = None) -> bytes:
        """Pack and send a pymavlink message; returns the bytes sent."""
        return self.send_raw(self.pack(msg), to)

    def send_hot(self, msg_id: int, values, to: Address | None = None) -> bytes:
        """Pack and send a hot message (see :data:`~fomuav_link.transport.mavlink_codec.HOT_MESSAGES`)."""
        return self.send_raw(self.pack_hot(msg_id, values), to)

    def send_frames(self, frames: list[bytes], to: Address | None = None, everyone: bool = True) -> None:
        """Send several whole frames as ONE datagram (MAVLink allows back-to-back frames in a UDP
        datagram; pymavlink, MAVSDK and QGroundControl parse them all) to ``to`` or every
        destination (``everyone=False``: only the remotes and the promoted peers, see
        :meth:`promote`); one tlog record per frame, written in one ``os.write`` after the sends."""
        if not frames:
            return
        sock = self._require()
        dests = (to,) if to is not None else (self._dests if everyone else self._full_dests)
        if not dests and not self.log_unsent:
            return
        stamp = self.clock_us()
        self.frames_out += len(frames)
        buf = b"".join(frames)
        for addr in dests:  # send first: the receiver starts while we log
            try:
                sock.sendto(buf, addr)
            except OSError:
                self.send_errors += 1
        if self.tlog is not None:
            self.tlog.write_many(stamp, frames)

    def send_raw(self, buf: bytes, to: Address | None = None) -> bytes:
        """Log ``buf`` (one whole frame) to the tlog once and send it to ``to`` or every destination
        (with no destination at all it is neither sent nor logged)."""
        sock = self._require()
        dests = (to,) if to is not None else self._dests
        if not dests and not self.log_unsent:  # nobody to talk to: nothing goes out, nothing is logged
            return buf
        if self.tlog is not None:
            self.tlog.write(self.clock_us(), buf)
        self.frames_out += 1
        for addr in dests:
            try:
                sock.sendto(buf, addr)
            except OSError:  # full send buffer, unreachable host: counted, never fatal
                self.send_errors += 1
        return buf
