"""Meta-tests: each package has a curated public surface, and every public name is documented."""

import importlib
import inspect

import pytest

PACKAGES = [
    "fomuav_link",
    "fomuav_link.fractional",
    "fomuav_link.model",
    "fomuav_link.network",
    "fomuav_link.control",
    "fomuav_link.transport",
    "fomuav_link.scenario",
    "fomuav_link.errors",
    "fomuav_link.kinds",
    "fomuav_link.timebase",
]


@pytest.mark.parametrize("name", PACKAGES)
def test_all_is_declared_and_resolvable(name):
    mod = importlib.import_module(name)
    exported = getattr(mod, "__all__", None)
    assert exported, f"{name} must declare __all__"
    assert len(set(exported)) == len(exported), f"{name}.__all__ has duplicates"
    missing = [n for n in exported if not hasattr(mod, n)]
    assert not missing, f"{name}.__all__ lists names it does not define: {missing}"


@pytest.mark.parametrize("name", PACKAGES)
def test_public_names_are_documented(name):
    mod = importlib.import_module(name)
    undocumented = []
    for n in getattr(mod, "__all__", ()):
        obj = getattr(mod, n)
        if (inspect.isclass(obj) or inspect.isfunction(obj)) and not (obj.__doc__ or "").strip():
            undocumented.append(n)
    assert not undocumented, f"{name}: public names without a docstring: {undocumented}"


def test_the_core_imports_no_process_package():
    """The arrows point one way: importing the core pulls in neither sitl, controllers nor fmu."""
    import subprocess
    import sys

    code = (
        "import sys, fomuav_link, fomuav_link.sim, fomuav_link.control, fomuav_link.network, "
        "fomuav_link.model, fomuav_link.fractional, fomuav_link.metrics, fomuav_link.report;"
        "bad = [m for m in sys.modules if m.split('.')[:2] in "
        "(['fomuav_link', p] for p in ('sitl', 'controllers', 'fmu', 'launch'))];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_numerics_import_nothing_else_of_ours():
    """fractional imports of ours only errors and _cbuild (the compile rule of its C kernel, stdlib only)."""
    import subprocess
    import sys

    code = (
        "import sys, fomuav_link.fractional;"
        "bad = [m for m in sys.modules if m.startswith('fomuav_link.') and not m.startswith("
        "('fomuav_link.fractional', 'fomuav_link.errors', 'fomuav_link._cbuild'))];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
