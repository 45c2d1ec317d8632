"""docs/ARCHITECTURE.md lists every module, and only modules that exist."""

from __future__ import annotations

import re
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
