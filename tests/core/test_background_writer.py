"""BackgroundWriter: atomic writes on a worker thread (the emulator's signing state), errors
returned to the caller, nothing lost at close. Real files, and a real failing path (a file where a directory should be)."""

from __future__ import annotations

import threading
import time

import pytest

from fomuav_link.errors import OutputError
from fomuav_link.transport.safe_io import BackgroundWriter


def test_every_path_gets_its_newest_text_and_close_waits_for_it(tmp_path):
    w = BackgroundWriter()
    for i in range(200):
        w.submit(tmp_path / f"f{i % 7}.json", f"{i}\n")
    w.close()
    for j in range(7):
        last = max(i for i in range(200) if i % 7 == j)
        assert (tmp_path / f"f{j}.json").read_text() == f"{last}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"f{j}.json" for j in range(7))  # no .tmp
    w.close()  # idempotent
    w.submit(tmp_path / "late.json", "after close\n")  # written at once, in the caller's thread
    assert (tmp_path / "late.json").read_text() == "after close\n"


def test_the_caller_never_waits_for_the_file_system(tmp_path):
    w = BackgroundWriter()
    w.submit(tmp_path / "a.json", "x")  # starts the worker
    assert any(t.name == "background-writer" for t in threading.enumerate())
    assert threading.current_thread().name != "background-writer"
    w.close()
    assert not any(t.name == "background-writer" for t in threading.enumerate())


def test_a_failed_write_is_raised_at_the_next_submit_and_at_close(tmp_path):
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("a file where a directory should be")
    bad = blocker / "state.json"  # ENOTDIR, as root too
    w = BackgroundWriter()
    w.submit(bad, "{}")
    with pytest.raises(OutputError) as first:
        w.close()
    assert str(bad) in str(first.value)
    w2 = BackgroundWriter()
    w2.submit(bad, "{}")
    for _ in range(100):  # the worker records the error; the next submit raises it
        if w2.error is not None:
            break
        time.sleep(0.01)
    with pytest.raises(OutputError):
        w2.submit(tmp_path / "good.json", "{}")
    with pytest.raises(OutputError):
        w2.close()
