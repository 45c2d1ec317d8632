"""What an install puts in site-packages: one import namespace, nothing generic."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import distribution

import fomuav_link

SUBPACKAGES = ("sitl", "controllers", "fmu", "launch")


def test_the_only_top_level_name_installed_is_fomuav_link():
    top = distribution("fomuav-link").read_text("top_level.txt")
    assert top is not None
    assert sorted(top.split()) == ["fomuav_link"]


def test_process_packages_live_under_the_namespace_and_nothing_generic_is_importable(tmp_path):
    # A fresh interpreter outside the source tree: only the installed names are importable.
    code = (
        "import importlib, importlib.util\n"
        f"for name in {SUBPACKAGES!r}:\n"
        "    assert importlib.util.find_spec(name) is None, name\n"
        "    importlib.import_module('fomuav_link.' + name)\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
    assert fomuav_link.__version__
