"""The state bus: binary layout, batching, the inbox's waits, in-memory and zenoh buses, liveliness.

Zenoh tests open real sessions on explicit 127.0.0.1 endpoints (scouting off) and a real
child process for the SIGKILL test.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from fomuav_link.errors import ProcessLost, ProtocolError, StepTimeout
from fomuav_link.transport.bus import (
    STATE_DTYPE,
    BatchingPublisher,
    MemoryBus,
    StateBatch,
    StateInbox,
    batch_size_for,
)
from fomuav_link.transport.zenoh_bus import (
    HEADER,
    ZenohBus,
    ZenohEndpoints,
    alive_key,
    decode_batch,
    encode_batch,
    mesh_endpoints,
    monitor_endpoints,
    router_endpoints,
    state_key,
)


def _batch(uav=3, k0=5, m=4, final=False):
    k = np.arange(k0, k0 + m)
    rng = np.random.default_rng(k0)
    return StateBatch.from_arrays(uav, k, k * 0.01, rng.normal(size=(m, 3)), rng.normal(size=(m, 3)), final)


def test_layout_is_the_documented_one():
    b = _batch(uav=7, k0=11, m=2, final=True)
    data = encode_batch(b, sent_ns=123456789)
    assert len(data) == 24 + 64 * 2
    assert data[:4] == b"FUAV" and data[4] == 1 and data[5] == 1
    assert int.from_bytes(data[6:8], "little") == 7 and int.from_bytes(data[8:12], "little") == 2
    assert int.from_bytes(data[16:24], "little", signed=True) == 123456789
    # first record: k int64, t float64, x[3], v[3], little-endian
    _k, t, *xv = np.frombuffer(data[24:88], dtype="<f8")
    assert np.frombuffer(data[24:32], dtype="<i8")[0] == 11
    assert t == b.t[0] and list(xv) == list(b.x[0]) + list(b.v[0])
    back, sent = decode_batch(data)
    assert sent == 123456789 and back.final and back.uav == 7
    assert back.records.tobytes() == b.records.tobytes()


@pytest.mark.parametrize(
    "mutate, words",
    [
        (lambda d: b"XXXX" + d[4:], "bad magic"),
        (lambda d: d[:4] + bytes([9]) + d[5:], "version 9"),
        (lambda d: d[:-1], "bytes for"),
        (lambda d: d[:10], "shorter than"),
        (lambda d: d[: 24 + 64] + d[24 : 24 + 64] + d[24 + 128 :], "not increasing"),
    ],
)
def test_malformed_messages_are_refused(mutate, words):
    with pytest.raises(ProtocolError, match=words):
        decode_batch(mutate(encode_batch(_batch())))


def test_batch_size_keeps_receivers_live():
    assert batch_size_for([0.08, 0.08], 0.01) == 8
    assert batch_size_for([0.08, 0.2], 0.01) == 8
    assert batch_size_for([0.005], 0.01) == 1
    assert batch_size_for([0.0], 0.01) == 1
    assert batch_size_for([], 0.01) == 1


def test_batching_publisher_sends_full_batches_then_the_rest_as_final():
    got = []

    class Sink:
        def publish(self, batch):
            got.append(batch)

    p = BatchingPublisher(2, Sink(), size=3)
    for k in range(7):
        p.add(k, k * 0.1, [k, 0, 0], [0, k, 0])
    assert [list(b.k) for b in got] == [[0], [1, 2, 3], [4, 5, 6]]
    p.add(7, 0.7, [7, 0, 0], [0, 7, 0])
    p.flush(final=True)
    assert list(got[-1].k) == [7] and got[-1].final and not got[0].final
    assert p.records == 8 and p.messages == 4


def test_inbox_waits_and_raises_for_a_lost_source():
    inbox = StateInbox([1, 2])
    inbox.deliver(_batch(uav=1, k0=0, m=3))
    with pytest.raises(StepTimeout, match="uav 2 needs 0 has -1"):
        inbox.wait_for({1: 2, 2: 0}, timeout=0.05)
    threading.Timer(0.05, inbox.deliver, args=(_batch(uav=2, k0=0, m=1),)).start()
    inbox.wait_for({1: 2, 2: 0}, timeout=2.0)
    threading.Timer(0.05, inbox.lose, args=(2,)).start()
    t0 = time.monotonic()
    with pytest.raises(ProcessLost, match="uav 2: lost"):
        inbox.wait_for({2: 5}, timeout=5.0)
    assert time.monotonic() - t0 < 4.0  # woken by the loss, not by the 5 s timeout
    assert list(inbox.drain(1)["k"]) == [0, 1, 2] and inbox.drain(1).size == 0


def test_inbox_continue_policy_holds_the_last_record_and_counts_gaps():
    inbox = StateInbox([4], hold_lost=True)
    inbox.deliver(_batch(uav=4, k0=0, m=2))
    inbox.deliver(_batch(uav=4, k0=5, m=1))  # steps 2..4 missing
    assert inbox.gaps == 1
    inbox.lose(4)
    inbox.wait_for({4: 100}, timeout=0.1)  # does not raise: the last record stands


def test_memory_bus_delivers_and_tracks_liveliness():
    bus = MemoryBus()
    events = []
    with bus.session() as mon:
        mon.watch_alive(lambda u, a: events.append((u, a)))
        a, b = bus.session(), bus.session()
        inbox = StateInbox([0])
        b.subscribe(0, inbox)
        a.declare_alive(0)
        bp = BatchingPublisher(0, a.publisher(0), 2)
        bp.add(0, 0.0, [1, 2, 3], [4, 5, 6])
        assert inbox.newest(0) == 0  # the first record goes alone
        bp.add(1, 0.1, [1, 2, 3], [4, 5, 6])
        assert inbox.newest(0) == 0  # not yet a full batch
        bp.add(2, 0.2, [1, 2, 3], [4, 5, 6])
        assert inbox.newest(0) == 2
        a.close()
        b.close()
    assert events == [(0, True), (0, False)]


def _pair_endpoints(port):
    host = "127.0.0.1"
    mon = monitor_endpoints(host, port, 2, "mesh")
    return mon, mesh_endpoints(host, port, 0, 2, []), mesh_endpoints(host, port, 1, 2, [0])


def test_zenoh_mesh_carries_batches_exactly(port_block):
    port = port_block(3)
    mon_ep, ep0, ep1 = _pair_endpoints(port)
    assert ep1.connect == (f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{port + 2}")
    with ZenohBus.open("t1", mon_ep) as _mon, ZenohBus.open("t1", ep0) as b0, ZenohBus.open("t1", ep1) as b1:
        seen = threading.Event()
        alive = set()

        def on_alive(u, up):
            (alive.add if up else alive.discard)(u)
            if 1 in alive:
                seen.set()

        b0.watch_alive(on_alive)
        inbox = StateInbox([0])
        b1.subscribe(0, inbox, measure_latency=True)
        b1.declare_alive(1)  # after the subscriber: its declaration travels first
        assert seen.wait(5.0), "uav 1's token never reached uav 0"
        pub = b0.publisher(0)
        sent = [_batch(uav=0, k0=8 * i, m=8) for i in range(20)]
        for b in sent:
            pub.publish(b)
        inbox.wait_for({0: 159}, timeout=5.0)
        got = inbox.drain(0)
        assert got.tobytes() == np.concatenate([b.records for b in sent]).tobytes()
        assert inbox.gaps == 0 and b1.callback_errors.count == 0
        assert b1.latency.summary()["count"] == 20
        # a malformed message on the key is counted, not raised into zenoh
        b0.session.put(state_key("t1", 0), b"garbage")
        deadline = time.monotonic() + 5
        while b1.callback_errors.count == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert b1.callback_errors.count == 1 and "ProtocolError" in b1.callback_errors.first


def test_zenoh_router_topology(port_block):
    port = port_block(2)
    rep = monitor_endpoints("127.0.0.1", port, 1, "router")
    assert rep.mode == "router"
    cep = router_endpoints("127.0.0.1", port, 1)
    with ZenohBus.open("t2", rep) as router, ZenohBus.open("t2", cep) as c0, ZenohBus.open("t2", cep) as c1:
        alive = threading.Event()
        router.watch_alive(lambda u, up: alive.set() if (u, up) == (0, True) else None)
        inbox = StateInbox([0])
        c1.subscribe(0, inbox)
        # c1 declares its token after its subscriber, on the same link: once c0 sees the token
        # through the router, the router knows the subscriber too (declarations stay in order)
        c1_seen = threading.Event()
        c0.watch_alive(lambda u, up: c1_seen.set() if (u, up) == (1, True) else None)
        c1.declare_alive(1)
        assert c1_seen.wait(5.0), "c1's token never reached c0 through the router"
        c0.declare_alive(0)
        assert alive.wait(5.0)
        c0.publisher(0).publish(_batch(uav=0, k0=0, m=3, final=True))
        inbox.wait_for({0: 2}, timeout=5.0)


_CHILD = """
import sys, time
from fomuav_link.transport.zenoh_bus import ZenohBus, mesh_endpoints
with ZenohBus.open("t3", mesh_endpoints("127.0.0.1", {port}, 0, 1, [])) as bus:
    bus.declare_alive(0)
    print("up", flush=True)
    time.sleep(60)
"""


def test_liveliness_sees_a_sigkilled_process_promptly(port_block):
    port = port_block(2)
    lost_at = []
    up = threading.Event()
    gone = threading.Event()

    def on_change(uav, alive):
        if uav == 0 and alive:
            up.set()
        elif uav == 0:
            lost_at.append(time.monotonic())
            gone.set()

    with ZenohBus.open("t3", monitor_endpoints("127.0.0.1", port, 1, "mesh")) as mon:
        mon.watch_alive(on_change)
        child = subprocess.Popen([sys.executable, "-c", _CHILD.format(port=port)], stdout=subprocess.PIPE, text=True)
        try:
            assert child.stdout.readline().strip() == "up"
            assert up.wait(10.0), "token of the child never seen"
            killed_at = time.monotonic()
            child.kill()
            # SPEC 7 measured 2-3 ms on an idle machine; the bound is generous for a loaded one
            # (the lease, 10 s, is what a miss would look like), the figure is reported
            assert gone.wait(5.0), "no liveliness DELETE within 5 s of SIGKILL"
            delay = lost_at[0] - killed_at
            print(f"liveliness DELETE {delay * 1e3:.1f} ms after SIGKILL")
            assert delay < 2.0, f"DELETE after {delay:.3f} s"
        finally:
            child.kill()
            child.wait()
            child.stdout.close()


def test_keys():
    assert state_key("r", 3) == "fomuav/r/uav/3/state" and alive_key("r", 3) == "fomuav/r/uav/3/alive"
    with pytest.raises(ValueError, match=r"zenoh\.run"):
        state_key("a/b", 0)
    assert HEADER.size == 24 and STATE_DTYPE.itemsize == 64
    assert ZenohEndpoints().multicast is False


def test_a_zenoh_config_file_wins_over_the_plan(tmp_path):
    from fomuav_link.errors import ConfigError
    from fomuav_link.transport.zenoh_bus import zenoh_config

    f = tmp_path / "z.json5"
    f.write_text(
        '{ mode: "client", connect: { endpoints: ["tcp/10.1.2.3:7447"] }, '
        "transport: { link: { tx: { lease: 9000 } } } }"
    )
    ep = mesh_endpoints("127.0.0.1", 30000, 2, 4, [1])
    cfg = zenoh_config(ep, f)
    assert cfg.get_json("mode") == '"client"'
    assert cfg.get_json("connect/endpoints") == '["tcp/10.1.2.3:7447"]'
    assert cfg.get_json("transport/link/tx/lease") == "9000"
    # what the file leaves alone comes from the plan
    assert cfg.get_json("scouting/multicast/enabled") == "false"
    plain = zenoh_config(ep)
    assert plain.get_json("listen/endpoints") == '["tcp/127.0.0.1:30002"]'
    assert plain.get_json("connect/endpoints") == '["tcp/127.0.0.1:30001","tcp/127.0.0.1:30004"]'
    with pytest.raises(ConfigError, match="--zenoh-config"):
        zenoh_config(ep, tmp_path / "missing.json5")
