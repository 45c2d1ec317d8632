"""The containment law's step in the C kernel (control/_claw.py, fk_law_step) against its numpy
reference, bit for bit: outputs, every operator's state, continuation across the two paths,
and the fallback to numpy for a step with a non-finite input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fomuav_link.control import make_controller
from fomuav_link.errors import FomuavError
from fomuav_link.fractional._ckernel import kernel, kernel_status, numpy_reference
from fomuav_link.scenario import load_scenario, parse_scenario, scenario_to_dict

needs_c = pytest.mark.skipif(kernel() is None, reason=f"no C kernel here: {kernel_status()}")


def _scenario(alpha: float, kind: str = "ftag", switching: str = "sign", nn: bool = True):
    d = scenario_to_dict(load_scenario("example2"))
    d["model"]["alpha"] = alpha
    d["controller"].update(kind=kind, switching=switching)
    d["controller"]["nn"]["enabled"] = nn
    return parse_scenario(d)


def _inputs(n: int, steps: int, seed: int):
    """Errors over many decades (a different order of operations changes the bits), exact zeros
    and negative zeros (sign and the power at 0), and a stretch that drives m_hat to its bounds."""
    rng = np.random.default_rng(seed)
    e = rng.standard_normal((steps, n, 3)) * np.exp(rng.uniform(-12.0, 3.0, (steps, n, 3)))
    ev = rng.standard_normal((steps, n, 3)) * np.exp(rng.uniform(-12.0, 3.0, (steps, n, 3)))
    e[::7, :, 0] = 0.0
    e[3::7, :, 1] = -0.0
    e[40:80, :, 2] = 25.0  # s_z large and positive for 40 steps: the mass law hits m_max
    return e, ev


def _run(sc, n: int, e, ev):
    c = make_controller(sc, n)
    c.reset()
    outs = [c.step(k, e[k], ev[k], e[k], ev[k]) for k in range(len(e))]
    return outs, c


def _flat(state):
    if isinstance(state, dict):
        return [v for key in sorted(state) for v in _flat(state[key])]
    if isinstance(state, (list, tuple)):
        return [v for item in state for v in _flat(item)]
    return [b"none"] if state is None else [np.asarray(state, dtype=float).tobytes()]


def _same(a, b) -> bool:
    return all(getattr(a, f.name).tobytes() == getattr(b, f.name).tobytes() for f in dataclasses.fields(a))


@needs_c
@pytest.mark.parametrize("alpha", [0.3, 0.5, 0.7, 0.9])
@pytest.mark.parametrize(
    "kind, switching, nn",
    [("ftag", "sign", True), ("ftag", "boundary", False), ("published", "boundary", True), ("baseline", "sign", True)],
)
def test_the_law_in_c_equals_its_numpy_reference(alpha, kind, switching, nn):
    sc = _scenario(alpha, kind, switching, nn)
    for n in (1, 10):
        e, ev = _inputs(n, 150, seed=n)
        got, c_law = _run(sc, n, e, ev)
        with numpy_reference():
            ref, np_law = _run(sc, n, e, ev)
        assert c_law._c, "the C path was not taken"
        assert not np_law._c
        assert all(_same(a, b) for a, b in zip(got, ref, strict=True)), (alpha, kind, switching, nn, n)
        assert _flat(c_law.get_state()) == _flat(np_law.get_state())


@needs_c
def test_a_state_taken_on_one_path_continues_on_the_other():
    sc = _scenario(0.7)
    e, ev = _inputs(4, 120, seed=5)
    whole, _ = _run(sc, 4, e, ev)
    c_law = make_controller(sc, 4)
    c_law.reset()
    first = [c_law.step(k, e[k], ev[k], e[k], ev[k]) for k in range(60)]
    with numpy_reference():
        np_law = make_controller(sc, 4)
    np_law.set_state(c_law.get_state())
    second = [np_law.step(k, e[k], ev[k], e[k], ev[k]) for k in range(60, 120)]
    assert all(_same(a, b) for a, b in zip(first + second, whole, strict=True))
    back = make_controller(sc, 4)
    back.set_state(np_law.get_state())
    assert _same(
        back.step(120, e[0], ev[0], e[0], ev[0]),
        _run(sc, 4, np.concatenate([e, e[:1]]), np.concatenate([ev, ev[:1]]))[0][-1],
    )


def _nan_step(sc, e, ev):
    """Six steps, then a step whose error holds a NaN: (what it raised, state before, after)."""
    c = make_controller(sc, 3)
    c.reset()
    for k in range(6):
        c.step(k, e[k], ev[k], e[k], ev[k])
    before = _flat(c.get_state())
    with pytest.raises(FomuavError) as info:
        c.step(6, e[6], ev[6], e[6], ev[6])
    return (type(info.value), str(info.value)), before, _flat(c.get_state()), c


@needs_c
def test_a_non_finite_error_takes_the_numpy_path_and_raises_as_it():
    sc = _scenario(0.5)
    e, ev = _inputs(3, 10, seed=2)
    e[6, 1, 0] = np.nan
    got, before, after, c_law = _nan_step(sc, e, ev)
    with numpy_reference():
        want, ref_before, ref_after, _ = _nan_step(sc, e, ev)
    assert c_law._c  # the C path ran the first steps, and gave this one to numpy
    assert got == want
    assert before == after == ref_before == ref_after  # nothing committed by the refused step
