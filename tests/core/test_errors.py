"""The error tree is what the code raises: no builtin exception leaves our code on purpose."""

from __future__ import annotations

import ast
import builtins
from pathlib import Path

import pytest

import fomuav_link
from fomuav_link import errors

ROOT = Path(__file__).resolve().parents[2]
PACKAGE_DIRS = ("fomuav_link", "sitl", "controllers", "launch", "fmu")
# What may be raised outside the tree: abstract methods, and the schema layer's own bug report.
ALLOWED = {
    "NotImplementedError": None,
    "TypeError": "fomuav_link/scenario.py",
    "SystemExit": "fomuav_link/cli.py",  # the command line exits
    "KeyboardInterrupt": "launch/launcher.py",  # re-raised after stopping the children
}
BUILTIN_EXCEPTIONS = {
    n
    for n in dir(builtins)
    if isinstance(getattr(builtins, n), type) and issubclass(getattr(builtins, n), BaseException)
}


def _raised_builtins():
    found = []
    for d in PACKAGE_DIRS:
        for path in (ROOT / d).rglob("*.py"):
            rel = path.relative_to(ROOT).as_posix()
            for node in ast.walk(ast.parse(path.read_text(), filename=rel)):
                if not isinstance(node, ast.Raise) or node.exc is None:
                    continue
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                name = exc.id if isinstance(exc, ast.Name) else None
                if name in BUILTIN_EXCEPTIONS and ALLOWED.get(name, "") not in (None, rel):
                    found.append(f"{rel}:{node.lineno}: raise {name}")
    return found


def test_no_builtin_exception_is_raised_outside_the_schema_layer():
    assert _raised_builtins() == []


def test_every_error_of_the_tree_is_exported_and_built_on_a_standard_exception():
    names = [n for n in errors.__all__ if isinstance(getattr(errors, n), type)]
    for name in names:
        cls = getattr(errors, name)
        assert issubclass(cls, errors.FomuavError) and cls.__doc__
        assert name in fomuav_link.__all__, name
        if cls is not errors.FomuavError:
            assert any(b.__module__ == "builtins" and b is not Exception for b in cls.__mro__), name


@pytest.mark.parametrize(
    "cls, std",
    [
        (errors.ConfigError, ValueError),
        (errors.UsageError, RuntimeError),
        (errors.StepTimeout, TimeoutError),
        (errors.ProtocolError, ConnectionError),
        (errors.FMUVariableError, KeyError),
    ],
)
def test_callers_can_catch_the_standard_exception(cls, std):
    with pytest.raises(std):
        raise cls("x")


def test_out_of_order_calls_are_usage_errors_not_bad_input():
    from fomuav_link.network import DelayedHistory

    h = DelayedHistory(0.01, 1.0)
    with pytest.raises(errors.UsageError) as info:
        h.at(0.0)
    assert not isinstance(info.value, errors.ConfigError)


def test_report_internal_writes_the_traceback(capsys):
    try:
        {}["missing"]
    except KeyError as exc:
        errors.report_internal("a test", exc)
    err = capsys.readouterr().err
    assert "internal error in a test: KeyError" in err and "Traceback" in err and "test_errors.py" in err
