"""The state bus over Eclipse Zenoh: key space, binary layout, session configuration, liveliness.

Key space (``<run>`` is ``scenario.zenoh.run``, one chunk without ``/ * $ ? #``)::

    fomuav/<run>/uav/<i>/state    state batches of UAV i (follower or leader), layout below
    fomuav/<run>/uav/<i>/alive    liveliness token of the process of UAV i
    fomuav/<run>/uav/<i>/done     liveliness token declared when that process finished normally
                                  (before it closes: "alive" then goes without a loss)

Binary layout of one ``state`` message (little-endian, 24-byte header, then
``count`` records of 64 bytes; total ``24 + 64 * count`` bytes)::

    offset size type     field
    0      4    bytes    magic b"FUAV"
    4      1    uint8    version (1)
    5      1    uint8    flags: bit 0 = final (the publisher sends nothing after this batch)
    6      2    uint16   uav id (must equal the id in the key)
    8      4    uint32   count of records
    12     4    uint32   reserved (0)
    16     8    int64    sender wall clock at publication, ns since the Unix epoch
                         (CLOCK_REALTIME; used only to measure transport latency)
    24 + 64 r:  one record r (r = 0 .. count-1), strictly increasing control steps
                (consecutive in lockstep; the real-time clock may skip steps)
           8    int64    k, control step
           8    float64  t = k * dt, s (simulated time; zenoh peers do not stamp samples)
           24   float64  x[3], position, m, NEU
           24   float64  v[3], a-order velocity, m/s^a, NEU

A follower publishes the state it read from its vehicle's telemetry (already
float32-rounded by MAVLink, carried exactly in float64); a leader publishes its
float64 reference. Batches hold up to ``floor(tau/dt)`` steps (see
:func:`fomuav_link.transport.bus.batch_size_for`).

Sessions (SPEC 5, 7): multicast scouting off, explicit endpoints, gossip off,
a configurable lease (``transport/link/tx/lease``). Two topologies:

- ``mesh``: process ``p`` (UAV ``p``; the launcher's monitor is ``p = n_uav``)
  is a ``peer`` listening on ``tcp/<host>:<base_port + p>``; it connects to the
  endpoints of the UAVs it listens to and to the monitor. Without gossip peers
  do not forward, so every pair that exchanges data has its own link.
- ``router``: one ``router``-mode session (opened by the launcher, no zenohd
  needed) listens on ``tcp/<host>:<base_port + n_uav>``; UAV processes are
  ``client`` sessions connected to it. This is the multi-host layout.

Callbacks run on zenoh's threads; their exceptions are caught and counted
(:class:`~fomuav_link.transport.bus.CallbackErrors`). Sessions are always
closed (``with ZenohBus.open(...) as bus``): an open session with a callback
subscriber keeps a process from exiting.
"""

from __future__ import annotations

import json
import re
import struct
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from ..errors import ConfigError, ProtocolError, TransportError
from .bus import STATE_DTYPE, CallbackErrors, StateBatch, StateInbox

__all__ = [
    "MAGIC",
    "VERSION",
    "HEADER",
    "FLAG_FINAL",
    "encode_batch",
    "decode_batch",
    "state_key",
    "alive_key",
    "done_key",
    "parse_uav_key",
    "ZenohEndpoints",
    "mesh_endpoints",
    "router_endpoints",
    "monitor_endpoints",
    "zenoh_config",
    "ZenohBus",
    "ZenohPublisher",
]

MAGIC = b"FUAV"
VERSION = 1
FLAG_FINAL = 0x01
#: struct of the 24-byte header: magic, version, flags, uav, count, reserved, sent_ns
HEADER = struct.Struct("<4sBBHIIq")
assert HEADER.size == 24 and STATE_DTYPE.itemsize == 64

_RUN_RE = re.compile(r"^[^/*$?#\s]+$")


def encode_batch(batch: StateBatch, sent_ns: int | None = None) -> bytes:
    """The bytes of one ``state`` message for ``batch`` (layout in the module docstring)."""
    if not 0 <= batch.uav <= 0xFFFF:
        raise ConfigError(f"batch.uav: must fit in uint16, got {batch.uav}")
    rec = batch.records
    if rec.dtype != STATE_DTYPE:
        rec = rec.astype(STATE_DTYPE)
    head = HEADER.pack(
        MAGIC,
        VERSION,
        FLAG_FINAL if batch.final else 0,
        batch.uav,
        rec.shape[0],
        0,
        time.time_ns() if sent_ns is None else sent_ns,
    )
    return head + rec.tobytes()


def decode_batch(data: bytes) -> tuple[StateBatch, int]:
    """``(batch, sent_ns)`` from the bytes of one ``state`` message; :class:`ProtocolError` if
    the magic, version or length is wrong or the steps do not increase."""
    if len(data) < HEADER.size:
        raise ProtocolError(f"state message: {len(data)} bytes, shorter than the {HEADER.size}-byte header")
    magic, version, flags, uav, count, _res, sent_ns = HEADER.unpack_from(data, 0)
    if magic != MAGIC:
        raise ProtocolError(f"state message: bad magic {magic!r} (expected {MAGIC!r})")
    if version != VERSION:
        raise ProtocolError(f"state message: version {version} not supported (this build reads {VERSION})")
    want = HEADER.size + count * STATE_DTYPE.itemsize
    if len(data) != want:
        raise ProtocolError(f"state message of uav {uav}: {len(data)} bytes for {count} records (expected {want})")
    rec = np.frombuffer(data, dtype=STATE_DTYPE, count=count, offset=HEADER.size)
    if count > 1 and np.any(np.diff(rec["k"]) < 1):
        raise ProtocolError(f"state message of uav {uav}: steps are not increasing")
    return StateBatch(uav=int(uav), records=rec, final=bool(flags & FLAG_FINAL)), int(sent_ns)


def _check_run(run: str) -> str:
    if not _RUN_RE.match(run):
        raise ConfigError(f"zenoh.run: {run!r} must be one key chunk (no '/', '*', '$', '?', '#', spaces)")
    return run


def state_key(run: str, uav: int) -> str:
    """``fomuav/<run>/uav/<uav>/state``."""
    return f"fomuav/{_check_run(run)}/uav/{int(uav)}/state"


def alive_key(run: str, uav: int) -> str:
    """``fomuav/<run>/uav/<uav>/alive`` (liveliness token)."""
    return f"fomuav/{_check_run(run)}/uav/{int(uav)}/alive"


def done_key(run: str, uav: int) -> str:
    """``fomuav/<run>/uav/<uav>/done`` (liveliness token of a process that finished normally)."""
    return f"fomuav/{_check_run(run)}/uav/{int(uav)}/done"


def parse_uav_key(key: str) -> int:
    """The UAV id in a ``fomuav/<run>/uav/<i>/...`` key."""
    parts = str(key).split("/")
    if len(parts) < 5 or parts[0] != "fomuav" or parts[2] != "uav":
        raise ProtocolError(f"key {key!r} is not in the fomuav/<run>/uav/<i>/... space")
    try:
        return int(parts[3])
    except ValueError:
        raise ProtocolError(f"key {key!r}: uav id {parts[3]!r} is not an integer") from None


# --------------------------------------------------------------------------- configuration


@dataclass(frozen=True)
class ZenohEndpoints:
    """How one session joins the network: ``mode`` (peer, client or router), ``listen`` and
    ``connect`` endpoint lists (``tcp/HOST:PORT``), gossip and multicast scouting switches,
    link ``lease_ms`` (how soon a frozen peer is declared gone)."""

    mode: Literal["peer", "client", "router"] = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    gossip: bool = False
    multicast: bool = False
    lease_ms: int = 3000


def _endpoint(host: str, port: int) -> str:
    if not 0 < port < 65536:
        raise ConfigError(f"zenoh.base_port: port {port} out of range (1..65535)")
    return f"tcp/[{host}]:{port}" if ":" in host else f"tcp/{host}:{port}"


def mesh_endpoints(
    host: str, base_port: int, uav: int | Iterable[int], n_uav: int, senders: Iterable[int], lease_ms: int = 3000
) -> ZenohEndpoints:
    """Peer of UAV ``uav`` in the mesh: listens on ``base_port + uav``, connects to its senders
    and to the monitor at ``base_port + n_uav``. A process hosting several UAVs (a tuple) listens
    on each one's port and connects to the senders it does not host."""
    uavs = (int(uav),) if isinstance(uav, (int, np.integer)) else tuple(int(u) for u in uav)
    connect = [_endpoint(host, base_port + int(s)) for s in sorted(set(senders)) if int(s) not in uavs]
    connect.append(_endpoint(host, base_port + n_uav))
    listen = tuple(_endpoint(host, base_port + u) for u in uavs)
    return ZenohEndpoints("peer", listen, tuple(connect), lease_ms=lease_ms)


def monitor_endpoints(host: str, base_port: int, n_uav: int, topology: str, lease_ms: int = 3000) -> ZenohEndpoints:
    """The launcher's session: in a mesh a peer on ``base_port + n_uav`` (the UAVs connect to it),
    with a router topology the router itself on the same port."""
    if topology not in ("mesh", "router"):
        raise ConfigError(f"zenoh.topology: must be 'mesh' or 'router', got {topology!r}")
    mode = "peer" if topology == "mesh" else "router"
    return ZenohEndpoints(mode, (_endpoint(host, base_port + n_uav),), (), lease_ms=lease_ms)


def router_endpoints(host: str, base_port: int, n_uav: int, lease_ms: int = 3000) -> ZenohEndpoints:
    """A UAV process as a client of the router at ``base_port + n_uav``."""
    return ZenohEndpoints("client", (), (_endpoint(host, base_port + n_uav),), lease_ms=lease_ms)


def zenoh_config(ep: ZenohEndpoints, base_file: str | Path | None = None):
    """A ``zenoh.Config`` for ``ep``. With ``base_file`` (a zenoh JSON5 config file), the file's
    settings win: ``mode``, ``listen/endpoints``, ``connect/endpoints`` and the scouting, gossip
    and lease keys of ``ep`` are applied only where the file leaves zenoh's default."""
    import zenoh

    if base_file is not None:
        try:
            cfg = zenoh.Config.from_file(str(base_file))
        except Exception as exc:  # zenoh raises its own ZError
            raise ConfigError(f"--zenoh-config: cannot read {base_file}: {exc}") from None
        default = zenoh.Config()
    else:
        cfg, default = zenoh.Config(), None
    values = {
        "mode": json.dumps(ep.mode),
        "listen/endpoints": json.dumps(list(ep.listen)),
        "connect/endpoints": json.dumps(list(ep.connect)),
        "scouting/multicast/enabled": json.dumps(ep.multicast),
        "scouting/gossip/enabled": json.dumps(ep.gossip),
        "transport/link/tx/lease": json.dumps(int(ep.lease_ms)),
    }
    for key, value in values.items():
        if default is not None and cfg.get_json(key) != default.get_json(key):
            continue  # set in the file
        cfg.insert_json5(key, value)
    return cfg


# --------------------------------------------------------------------------- the bus


class ZenohPublisher:
    """Publishes the batches of one UAV on its state key (reliable, blocking congestion control:
    lockstep must never drop a step). ``latency`` hooks are on the receiver side."""

    def __init__(self, publisher, uav: int):
        self._pub = publisher
        self.uav = uav
        self.bytes_sent = 0

    def publish(self, batch: StateBatch) -> None:
        if batch.uav != self.uav:
            raise ConfigError(f"batch.uav: publisher of uav {self.uav} cannot send uav {batch.uav}")
        data = encode_batch(batch)
        self._pub.put(data)
        self.bytes_sent += len(data)


@dataclass
class LatencyLog:
    """Wall-clock transport latencies of received batches (receiver clock minus sender stamp), s."""

    samples: list[float] = field(default_factory=list)

    def add(self, sent_ns: int) -> None:
        self.samples.append((time.time_ns() - sent_ns) * 1e-9)

    def summary(self) -> dict:
        """count, mean, p50, p99, max (s); empty dict without samples."""
        if not self.samples:
            return {}
        a = np.asarray(self.samples)
        return {
            "count": int(a.size),
            "mean": float(a.mean()),
            "p50": float(np.percentile(a, 50)),
            "p99": float(np.percentile(a, 99)),
            "max": float(a.max()),
        }


class ZenohBus:
    """A zenoh session speaking the state bus (:class:`~fomuav_link.transport.bus.StateBus`).

    Open with :meth:`open` (the constructor does no I/O) and close with :meth:`close` or a
    ``with`` block. ``callback_errors`` counts exceptions raised in callbacks (a malformed
    message counts there too); ``latency`` collects transport latencies of received batches.
    """

    def __init__(self, run: str, session):
        self.run = _check_run(run)
        self.session = session
        self.callback_errors = CallbackErrors()
        self.latency = LatencyLog()
        self._entities: list = []
        self._closed = False

    @classmethod
    def open(cls, run: str, endpoints: ZenohEndpoints, base_file: str | Path | None = None) -> ZenohBus:
        """Open a session for ``endpoints`` (see :func:`zenoh_config`)."""
        import zenoh

        _check_run(run)
        cfg = zenoh_config(endpoints, base_file)
        try:
            session = zenoh.open(cfg)
        except Exception as exc:
            raise TransportError(
                f"zenoh: cannot open a {endpoints.mode} session "
                f"(listen {list(endpoints.listen)}, connect {list(endpoints.connect)}): {exc}"
            ) from None
        return cls(run, session)

    def publisher(self, uav: int) -> ZenohPublisher:
        import zenoh

        pub = self.session.declare_publisher(
            state_key(self.run, uav),
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        self._entities.append(pub)
        return ZenohPublisher(pub, int(uav))

    def subscribe(self, uav: int, inbox: StateInbox, measure_latency: bool = False) -> None:
        want = int(uav)
        latency = self.latency

        def on_sample(sample) -> None:
            batch, sent_ns = decode_batch(sample.payload.to_bytes())
            if batch.uav != want:
                raise ProtocolError(f"state message on the key of uav {want} says uav {batch.uav}")
            if measure_latency:
                latency.add(sent_ns)
            inbox.deliver(batch)

        sub = self.session.declare_subscriber(state_key(self.run, want), self.callback_errors.wrap(on_sample))
        self._entities.append(sub)

    def declare_alive(self, uav: int) -> None:
        self._entities.append(self.session.liveliness().declare_token(alive_key(self.run, uav)))

    def watch_alive(self, on_change: Callable[[int, bool], None]) -> None:
        import zenoh

        put = zenoh.SampleKind.PUT

        def on_token(sample) -> None:
            on_change(parse_uav_key(str(sample.key_expr)), sample.kind == put)

        sub = self.session.liveliness().declare_subscriber(
            f"fomuav/{self.run}/uav/*/alive", self.callback_errors.wrap(on_token), history=True
        )
        self._entities.append(sub)

    def declare_done(self, uav: int) -> None:
        self._entities.append(self.session.liveliness().declare_token(done_key(self.run, uav)))

    def watch_done(self, on_done: Callable[[int], None]) -> None:
        import zenoh

        put = zenoh.SampleKind.PUT

        def on_token(sample) -> None:
            if sample.kind == put:
                on_done(parse_uav_key(str(sample.key_expr)))

        sub = self.session.liveliness().declare_subscriber(
            f"fomuav/{self.run}/uav/*/done", self.callback_errors.wrap(on_token), history=True
        )
        self._entities.append(sub)

    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for ent in reversed(self._entities):
            try:
                ent.undeclare()
            except Exception:
                pass
        self._entities.clear()
        self.session.close()

    def __enter__(self) -> ZenohBus:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
