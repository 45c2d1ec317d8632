"""The compiled kernel (csrc/fomuav_frac.c) against the numpy reference, bit for bit, and the
numpy fallback where no compiler is found (said once, at start)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from fomuav_link.control import make_controller
from fomuav_link.fractional import CaputoDerivative, GLStepper, PIStepper, RLCascade, RLIntegral, ShortMemory
from fomuav_link.fractional._ckernel import kernel, kernel_status, numpy_reference
from fomuav_link.model import FractionalPlant
from fomuav_link.scenario import apply_overrides, load_scenario, parse_scenario, scenario_to_dict
from fomuav_link.sim import simulate

ALPHAS = [0.3, 0.5, 0.7, 0.9]
MEMORIES = ["soe", "full"]

needs_c = pytest.mark.skipif(kernel() is None, reason=f"no C kernel here: {kernel_status()}")


def _wild(rng, shape):
    """Samples spread over 30 decades: a different order of additions changes the bits."""
    return rng.standard_normal(shape) * np.exp(rng.uniform(-35.0, 35.0, shape))


def _operators_run(alpha, memory, steps=150):
    rng = np.random.default_rng(int(alpha * 10))
    ops = [
        ("I step (4, 3)", RLIntegral(alpha, 0.01, (4, 3), memory=memory, horizon=60.0), "step"),
        ("I push (1, 3)", RLIntegral(1 - alpha, 0.01, (1, 3), memory=memory, horizon=60.0), "push"),
        ("I step (2, 3, 5)", RLIntegral(alpha, 0.01, (2, 3, 5), memory=memory, horizon=60.0), "step"),
        ("D push (3,)", CaputoDerivative(alpha, 0.01, (3,), memory=memory, horizon=60.0), "push"),
        ("I short", RLIntegral(alpha, 0.01, (3,), memory=ShortMemory(0.05)), "step"),
    ]
    cascade = RLCascade(alpha, 1e-3, np.ones((2, 3)), -np.ones((2, 3)), memory=memory, horizon=60.0)
    gl = GLStepper(alpha, 0.01, np.zeros(3), memory=memory, horizon=60.0)
    pi = PIStepper(alpha, 0.01, np.ones(2), lambda t, y: -y, memory=memory, horizon=60.0)
    out = []
    for _ in range(steps):
        for _name, op, kind in ops:
            x = _wild(rng, op.shape)
            out.append(op.step(x, _wild(rng, op.shape)) if kind == "step" else op.push(x))
        out += list(cascade.advance(_wild(rng, (11, 2, 3))))
        out.append(gl.step(_wild(rng, 3)))
        out.append(pi.step())
    states = [op.get_state() for _n, op, _k in ops] + [cascade.integral_states()]
    return out, states, [op for _n, op, _k in ops] + [cascade]


def _flat_state(obj):
    if isinstance(obj, dict):
        return [v for key in sorted(obj) for v in _flat_state(obj[key])]
    if isinstance(obj, (list, tuple)):
        return [v for item in obj for v in _flat_state(item)]
    return [np.asarray(obj, dtype=float).tobytes()] if obj is not None else [b"none"]


@needs_c
@pytest.mark.parametrize("memory", MEMORIES)
@pytest.mark.parametrize("alpha", ALPHAS)
def test_operators_in_c_equal_the_numpy_reference_bit_for_bit(alpha, memory):
    with numpy_reference():
        ref, ref_states, ref_ops = _operators_run(alpha, memory)
    out, states, ops = _operators_run(alpha, memory)
    if memory == "soe":  # the two runs took the two paths
        assert all(op._hist.c_kernel() is not None for op in ops)
        assert all(op._hist.c_kernel() is None for op in ref_ops)
    assert len(out) == len(ref)
    for k, (a, b) in enumerate(zip(out, ref, strict=True)):
        assert a.tobytes() == b.tobytes(), f"output {k} differs"
    assert _flat_state(states) == _flat_state(ref_states)


@needs_c
@pytest.mark.parametrize("memory", MEMORIES)
def test_a_state_taken_on_one_implementation_continues_on_the_other(memory):
    rng = np.random.default_rng(5)
    xs = _wild(rng, (120, 4, 3))
    whole = RLIntegral(0.7, 0.01, (4, 3), memory=memory, horizon=60.0)
    ref = [whole.step(x, x) for x in xs]  # C throughout
    with numpy_reference():
        first = RLIntegral(0.7, 0.01, (4, 3), memory=memory, horizon=60.0)
        part = [first.step(x, x) for x in xs[:77]]
    second = RLIntegral(0.7, 0.01, (4, 3), memory=memory, horizon=60.0)  # C
    second.set_state(first.get_state())
    part += [second.step(x, x) for x in xs[77:]]
    assert all(a.tobytes() == b.tobytes() for a, b in zip(part, ref, strict=True))


def _example2(alpha, memory, duration=0.5):
    d = scenario_to_dict(apply_overrides(load_scenario("example2"), duration=duration, memory=memory))
    d["model"]["alpha"] = alpha
    return parse_scenario(d)


@needs_c
@pytest.mark.parametrize("memory", MEMORIES)
@pytest.mark.parametrize("alpha", ALPHAS)
def test_plant_in_c_equals_the_numpy_plant(alpha, memory):
    sc = _example2(alpha, memory)
    u = np.random.default_rng(2).uniform(-8.0, 30.0, (60, 10, 3))

    def run():
        p = FractionalPlant.from_scenario(sc)
        outs = [p.reset()]
        outs += [p.step(u[k], k) for k in range(len(u))]
        return outs, p._c

    with numpy_reference():
        ref, ref_c = run()
    got, got_c = run()
    assert ref_c is None and got_c is not None  # the accelerations ran in numpy, then in C
    for a, b in zip(got, ref, strict=True):
        for f in ("x", "v", "m_true", "u_applied", "saturated"):
            assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), f


@needs_c
def test_controller_and_simulator_in_c_equal_the_numpy_reference():
    sc = _example2(0.9, "soe", duration=1.0)
    rng = np.random.default_rng(3)
    e, ev = rng.normal(size=(100, 10, 3)), rng.normal(size=(100, 10, 3))

    def law():
        c = make_controller(sc, 10)
        c.reset()
        return [c.step(k, e[k], ev[k], e[k], ev[k]).u_c for k in range(100)]

    with numpy_reference():
        ref, sim_ref = law(), simulate(sc)
    got, sim = law(), simulate(sc)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(got, ref, strict=True))
    assert sim.x.tobytes() == sim_ref.x.tobytes() and sim.u_c.tobytes() == sim_ref.u_c.tobytes()


_PROBE = (
    "import logging, sys\n"
    "logging.basicConfig(level=logging.INFO, stream=sys.stderr)\n"
    "from fomuav_link.fractional._ckernel import kernel, kernel_status\n"
    "from fomuav_link.fractional import RLIntegral\n"
    "a = RLIntegral(0.9, 0.01, (3,)); b = RLIntegral(0.5, 0.01, (2,))\n"
    "for k in range(5): a.step([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]); b.push([1.0, 2.0])\n"
    "print(kernel_status())\n"
)


def _probe(tmp_path, **env):
    full = {**os.environ, "FOMUAV_CACHE": str(tmp_path / "cache"), **env}
    return subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, env=full, timeout=120)


def test_without_a_compiler_the_numpy_path_runs_and_says_so_once(tmp_path):
    out = _probe(tmp_path, CC=str(tmp_path / "no-such-cc"), FOMUAV_KERNEL="auto")
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("numpy reference: no C compiler found")
    warnings = [line for line in out.stderr.splitlines() if "numpy reference path" in line]
    assert len(warnings) == 1, out.stderr
    assert "WARNING" in warnings[0] and "no-such-cc" in warnings[0]
    assert not (tmp_path / "cache").exists() or not list((tmp_path / "cache").glob("*.so"))


@needs_c
def test_a_fresh_cache_builds_the_kernel_once_and_reuses_it(tmp_path):
    first = _probe(tmp_path)
    assert first.returncode == 0, first.stderr
    assert first.stdout.startswith("C kernel "), first.stdout
    built = list((tmp_path / "cache").glob("fomuav_frac-*.so"))
    assert len(built) == 1
    mtime = built[0].stat().st_mtime_ns
    # the cached build is used even with no compiler around
    again = _probe(tmp_path, CC=str(tmp_path / "no-such-cc"))
    assert again.stdout.strip() == first.stdout.strip()
    assert built[0].stat().st_mtime_ns == mtime


def test_kernel_c_without_a_compiler_is_a_clear_error(tmp_path):
    out = _probe(tmp_path, CC=str(tmp_path / "no-such-cc"), FOMUAV_KERNEL="c")
    assert out.returncode != 0
    assert "FOMUAV_KERNEL=c but no C compiler found" in out.stderr


def test_kernel_numpy_is_the_reference_and_says_so(tmp_path):
    out = _probe(tmp_path, FOMUAV_KERNEL="numpy")
    assert out.returncode == 0
    assert out.stdout.startswith("numpy reference (FOMUAV_KERNEL=numpy)")
    assert "numpy reference (FOMUAV_KERNEL=numpy)" in out.stderr


def test_the_constants_header_is_generated_from_the_python_numerics():
    from fomuav_link.fractional._ckernel import CONSTANTS_HEADER, check_constants_header, render_constants_header

    assert check_constants_header() is None
    assert "#define FK_N_NEAR 10 " in render_constants_header()
    assert CONSTANTS_HEADER.read_text() == render_constants_header()


@needs_c
def test_live_plant_parameters_take_effect_on_the_c_path_as_on_numpy():
    sc = _example2(0.9, "soe")
    u = np.random.default_rng(4).uniform(-8.0, 30.0, (40, 10, 3))
    changes = {
        5: ("effectiveness", 0.4, 1),
        10: ("upper", 3.0, 0),
        15: ("bias_scale", 2.0, 2),
        20: ("payload", 1.2, None),
    }

    def run():
        p = FractionalPlant.from_scenario(sc)
        outs = [p.reset()]
        for k in range(len(u)):
            if k in changes:
                name, value, axis = changes[k]
                p.set_parameter(3, name, value, axis)
            outs.append(p.step(u[k], k))
        return outs

    with numpy_reference():
        ref = run()
    got = run()
    for a, b in zip(got, ref, strict=True):
        assert a.x.tobytes() == b.x.tobytes() and a.u_applied.tobytes() == b.u_applied.tobytes()
    assert not np.array_equal(got[8].u_applied[3], got[4].u_applied[3])  # the change took effect
