"""docs/ARCHITECTURE.md lists every module, and only modules that exist."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE_DIRS = ("fomuav_link", "sitl", "controllers", "launch", "fmu")


def _listed() -> set[str]:
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    block = text.split("<!-- modules -->", 1)[1].split("<!-- /modules -->", 1)[0]
    listed: set[str] = set()
    stack: list[tuple[int, str]] = []  # (indent, folder)
    for line in block.splitlines():
        m = re.match(r"^( +)(\S+)", line)
        if not m:
            continue
        indent, word = len(m.group(1)), m.group(2)
        while stack and stack[-1][0] >= indent:
            stack.pop()
        prefix = "/".join(f for _, f in stack)
        if word.endswith("/"):
            stack.append((indent, word.rstrip("/")))
            continue
        names = re.match(r"^( +)([\w.]+\.py(?:, [\w.]+\.py)*)", line).group(2)
        for name in names.split(", "):
            listed.add(f"{prefix}/{name}" if prefix else name)
    return listed


def _modules() -> set[str]:
    found = set()
    for d in PACKAGE_DIRS:
        for p in (ROOT / d).rglob("*.py"):
            rel = p.relative_to(ROOT).as_posix()
            if p.name == "__init__.py" and rel != "fomuav_link/__init__.py":
                continue
            found.add(rel)
    return found


def test_every_module_is_on_the_map_and_every_listed_file_exists():
    listed, modules = _listed(), _modules()
    assert not modules - listed, f"docs/ARCHITECTURE.md does not list {sorted(modules - listed)}"
    assert not listed - modules, f"docs/ARCHITECTURE.md lists files that do not exist: {sorted(listed - modules)}"


def test_first_files_to_open_exist():
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    table = text.split("## Where to start", 1)[1].split("\n## ", 1)[0]
    paths = re.findall(r"`([\w/.]+\.(?:py|md|toml|c))`", table)
    assert len(paths) >= 10
    missing = []
    for p in paths:
        candidates = [ROOT / p, ROOT / "fomuav_link" / p]
        if not any(c.exists() for c in candidates):
            missing.append(p)
    assert not missing, missing


def test_a_controller_process_never_loads_the_vehicle_package():
    """The controllers read PX4 modes from transport.px4_modes: importing fomuav_link.sitl (the
    whole vehicle, ~0.1-0.2 s of CPU) at a controller's first HEARTBEAT stalled ten processes at
    once, one second into every run (5 % of a 10 s realtime run's steps missed)."""
    code = (
        "import sys, types, fomuav_link.controllers.follower_cli;"
        "from fomuav_link.controllers.vehicle_client import VehicleClient;"
        "c = VehicleClient.__new__(VehicleClient);"
        "c._disarmed, c._mode, c.uav, c.k, c.stats = None, None, 3, 0, types.SimpleNamespace(unexpected=[]);"
        "[c._watch(types.SimpleNamespace(base_mode=129, custom_mode=m)) for m in (393216, 50593792)];"  # a HEARTBEAT
        "print(sorted(m for m in sys.modules if m.startswith('fomuav_link.sitl')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out
