"""tlog records: written one os.write each, read back to the last complete record."""

from __future__ import annotations

import subprocess
import sys

from pymavlink.dialects.v20 import common as mavlink2

from fomuav_link.transport.tlog import TlogWriter, read_tlog


def _packets(n: int) -> list[bytes]:
    mav = mavlink2.MAVLink(None, 1, 1)
    out = []
    for i in range(n):
        mav.seq = i % 256
        msg = mav.heartbeat_encode(2, 12, 0, i, 3) if i % 2 else mav.statustext_encode(6, f"record {i}".encode())
        out.append(bytes(msg.pack(mav)))
    return out


def test_roundtrip_and_torn_tail(tmp_path):
    path = tmp_path / "a.tlog"
    pk = _packets(20)
    with TlogWriter(path) as w:
        for i, p in enumerate(pk):
            w.write(1_600_000_000_000_000 + i, p)
    assert w.records == 20 and not w.is_open
    got = read_tlog(path)
    assert got.trailing_bytes == 0
    assert [r.packet for r in got.records] == pk
    assert [r.t_us for r in got.records] == [1_600_000_000_000_000 + i for i in range(20)]
    data = path.read_bytes()
    for cut in (1, 7, 8, 9, len(pk[-1]) + 7):  # a torn last record of every kind
        path.write_bytes(data[:-cut])
        torn = read_tlog(path)
        assert len(torn.records) == 19 and torn.records[-1].packet == pk[-2]
        assert torn.trailing_bytes == 8 + len(pk[-1]) - cut


def test_mavlogdump_reads_it(tmp_path):
    path = tmp_path / "b.tlog"
    pk = _packets(6)
    with TlogWriter(path) as w:
        for i, p in enumerate(pk):
            w.write(1_600_000_000_000_000 + 1000 * i, p)
    out = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout.splitlines()
    assert [line.split(": ", 1)[1].split(" ")[0] for line in out] == ["STATUSTEXT", "HEARTBEAT"] * 3
