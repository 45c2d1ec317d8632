"""Shapes, batch-vs-alone bit identity, save/restore, reset, validation, public surface."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import fomuav_link.fractional as frac
from fomuav_link.errors import ConfigError
from fomuav_link.fractional import CaputoDerivative, GLStepper, PIStepper, RLIntegral, ShortMemory

MEMORIES = ["soe", "full", ShortMemory(window_s=0.2)]
N_STEPS = 120


def _inputs(shape, n=N_STEPS, seed=1):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n,) + tuple(shape))


class Driver:
    """Uniform 'feed one sample, get one output' view of every component."""

    def __init__(self, kind, shape, memory, order=0.7, dt=0.01):
        self.kind = kind
        kw = dict(memory=memory, horizon=60.0)
        if kind == "rl":
            self.obj = RLIntegral(order, dt, shape, **kw)
        elif kind == "rl_step":
            self.obj = RLIntegral(order, dt, shape, **kw)
        elif kind == "caputo":
            self.obj = CaputoDerivative(order, dt, shape, **kw)
        elif kind == "gl":
            self.obj = GLStepper(order, dt, np.ones(shape), **kw)
        elif kind == "pi":
            self.forcing = None
            self.obj = PIStepper(order, dt, np.ones(shape), self._f, **kw)

    def _f(self, t, y):
        return -y + math.sin(3 * t) + 0.1 * self.forcing

    def feed(self, x):
        if self.kind == "rl":
            return self.obj.push(x)
        if self.kind == "rl_step":
            return self.obj.step(x, 0.5 * x)  # a jump at every grid point
        if self.kind == "caputo":
            return self.obj.push(x)
        if self.kind == "gl":
            return self.obj.step(-self.obj.y + x)
        self.forcing = x
        return self.obj.step()


KINDS = ["rl", "rl_step", "caputo", "gl", "pi"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("shape", [(), (3,), (10, 3)])
def test_output_shapes(kind, shape):
    d = Driver(kind, shape, "soe")
    for x in _inputs(shape, 5):
        out = d.feed(x)
        assert isinstance(out, np.ndarray) and out.shape == shape and out.dtype == float
    assert d.obj.n in (4, 5)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("memory", MEMORIES, ids=["soe", "full", "short"])
def test_a_row_in_a_batch_is_bit_identical_to_the_row_alone(kind, memory):
    X = _inputs((10, 3))
    batch = Driver(kind, (10, 3), memory)
    alone = Driver(kind, (1, 3), memory)
    vec = Driver(kind, (3,), memory)
    scalar = Driver(kind, (), memory)
    for x in X:
        b = batch.feed(x)
        assert np.array_equal(alone.feed(x[4:5]), b[4:5])
        assert np.array_equal(vec.feed(x[4]), b[4])
        assert np.array_equal(scalar.feed(x[4, 1]), b[4, 1])


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("memory", MEMORIES, ids=["soe", "full", "short"])
def test_save_and_restore_continue_bit_identically(kind, memory):
    X = _inputs((2, 3))
    d = Driver(kind, (2, 3), memory)
    for x in X[:50]:
        d.feed(x)
    state = d.obj.get_state()
    n_saved = d.obj.n
    first = [d.feed(x) for x in X[50:]]
    d.obj.set_state(state)
    assert d.obj.n == n_saved
    again = [d.feed(x) for x in X[50:]]
    assert np.array_equal(np.array(first), np.array(again))
    # into a fresh object, too
    other = Driver(kind, (2, 3), memory)
    other.obj.set_state(state)
    assert np.array_equal(np.array([other.feed(x) for x in X[50:]]), np.array(first))
    # the saved dict was a copy: running on did not change it
    third = Driver(kind, (2, 3), memory)
    third.obj.set_state(state)
    assert np.array_equal(third.feed(X[50]), first[0])


@pytest.mark.parametrize("kind", KINDS)
def test_reset_is_a_fresh_start(kind):
    X = _inputs((3,))
    d = Driver(kind, (3,), "soe")
    first = [d.feed(x) for x in X]
    d.obj.reset()
    assert d.obj.n == 0
    assert np.array_equal(np.array([d.feed(x) for x in X]), np.array(first))


def test_n_exponentials():
    assert RLIntegral(0.9, 1e-3, ()).n_exponentials == frac.build_soe(0.9, 1e-3, 3600.0).size
    assert RLIntegral(0.9, 1e-3, (), memory="full").n_exponentials == 0
    assert RLIntegral(1.0, 1e-3, ()).n_exponentials == 0
    assert CaputoDerivative(0.9, 1e-3, ()).n_exponentials == frac.build_soe(0.1, 1e-3, 3600.0).size
    assert GLStepper(0.5, 1e-3, 0.0).n_exponentials > 0
    assert PIStepper(0.5, 1e-3, 0.0, lambda t, y: y, memory="full").n_exponentials == 0


@pytest.mark.parametrize("order", [-0.2, 1.5, float("nan"), float("inf"), True, "0.5", None])
def test_bad_order(order):
    with pytest.raises(ConfigError, match="order must be a number in"):
        RLIntegral(order, 0.01, ())
    with pytest.raises(ConfigError, match="order"):
        CaputoDerivative(order, 0.01, ())
    with pytest.raises(ConfigError, match="order"):
        GLStepper(order, 0.01, 0.0)
    with pytest.raises(ConfigError, match="order"):
        PIStepper(order, 0.01, 0.0, lambda t, y: y)


def test_the_integer_ends_of_the_orders():
    """I^0 (identity) and I^1 for the integral, D^1 (backward difference) for the derivative: the
    integer order a = 1 through the same operators; the steppers stay fractional (0 < a < 1)."""
    RLIntegral(1.0, 0.01, ())
    RLIntegral(0.0, 0.01, ())
    CaputoDerivative(1.0, 0.01, ())
    with pytest.raises(ConfigError, match=r"order must be a number in \(0, 1\]"):
        CaputoDerivative(0.0, 0.01, ())
    for order in (0.0, 1.0):
        with pytest.raises(ConfigError, match="order"):
            GLStepper(order, 0.01, 0.0)
        with pytest.raises(ConfigError, match="order"):
            PIStepper(order, 0.01, 0.0, lambda t, y: y)


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan"), float("inf"), "0.01"])
def test_bad_dt(dt):
    with pytest.raises(ConfigError, match="dt must be a finite number > 0"):
        RLIntegral(0.5, dt, ())
    with pytest.raises(ConfigError, match="dt"):
        CaputoDerivative(0.5, dt, ())
    with pytest.raises(ConfigError, match="dt"):
        GLStepper(0.5, dt, 0.0)
    with pytest.raises(ConfigError, match="dt"):
        PIStepper(0.5, dt, 0.0, lambda t, y: y)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_samples_raise_a_value_error_naming_the_argument(bad):
    x = np.zeros((2, 3))
    x[1, 2] = bad
    op = RLIntegral(0.5, 0.01, (2, 3))
    with pytest.raises(ConfigError, match="g contains NaN or Inf"):
        op.push(x)
    with pytest.raises(ValueError, match="g_end contains NaN or Inf"):
        op.step(np.zeros((2, 3)), x)
    with pytest.raises(ConfigError, match="g_start contains NaN or Inf"):
        op.step(x, np.zeros((2, 3)))
    with pytest.raises(ConfigError, match="y contains NaN or Inf"):
        CaputoDerivative(0.5, 0.01, (2, 3)).push(x)
    with pytest.raises(ConfigError, match="f_n contains NaN or Inf"):
        GLStepper(0.5, 0.01, np.zeros((2, 3))).step(x)
    with pytest.raises(ConfigError, match="y0 contains NaN or Inf"):
        GLStepper(0.5, 0.01, x)
    with pytest.raises(ConfigError, match=r"f\(t, y\) contains NaN or Inf"):
        PIStepper(0.5, 0.01, np.zeros((2, 3)), lambda t, y: y + x).step()
    assert op.n == 0  # a refused sample leaves the operator untouched


def test_wrong_shapes():
    op = RLIntegral(0.5, 0.01, (10, 3))
    with pytest.raises(ConfigError, match=r"g has shape \(3,\), expected \(10, 3\)"):
        op.push(np.zeros(3))
    with pytest.raises(ConfigError, match=r"g_end has shape \(10, 3, 1\)"):
        op.step(np.zeros((10, 3)), np.zeros((10, 3, 1)))
    with pytest.raises(ConfigError, match=r"y has shape \(\), expected \(2,\)"):
        CaputoDerivative(0.5, 0.01, (2,)).push(1.0)
    with pytest.raises(ConfigError, match=r"f_n has shape \(4,\), expected \(3,\)"):
        GLStepper(0.5, 0.01, np.zeros(3)).step(np.zeros(4))
    with pytest.raises(ConfigError, match=r"f\(t, y\) has shape \(2,\), expected \(\)"):
        PIStepper(0.5, 0.01, 0.0, lambda t, y: np.zeros(2)).step()
    with pytest.raises(ConfigError, match="shape must be a tuple of non-negative ints"):
        RLIntegral(0.5, 0.01, (3, -1))
    with pytest.raises(ConfigError, match="g must be a numeric array"):
        RLIntegral(0.5, 0.01, ()).push("abc")


@pytest.mark.parametrize("memory", ["short", "bogus", None, 5.0, ("soe",)])
def test_bad_memory_spec_names_the_argument(memory):
    with pytest.raises(ConfigError, match="memory must be 'full', 'soe' or ShortMemory"):
        RLIntegral(0.5, 0.01, (), memory=memory)
    with pytest.raises(ConfigError, match="memory must be"):
        PIStepper(0.5, 0.01, 0.0, lambda t, y: y, memory=memory)


@pytest.mark.parametrize("w", [0.0, -1.0, float("nan"), "5"])
def test_bad_short_window(w):
    with pytest.raises(ConfigError, match=r"ShortMemory\.window_s must be"):
        ShortMemory(window_s=w)


def test_bad_state_dicts():
    op = RLIntegral(0.5, 0.01, (3,))
    op.push(np.ones(3))
    op.push(np.ones(3))
    with pytest.raises(ConfigError, match="state must be a dict"):
        op.set_state([1, 2])
    state = op.get_state()
    del state["history"]
    with pytest.raises(ConfigError, match="missing key 'history'"):
        op.set_state(state)
    state = RLIntegral(0.5, 0.01, (4,)).get_state()
    with pytest.raises(ConfigError, match="has shape"):
        op.set_state(state)
    with pytest.raises(ConfigError, match="f must be callable"):
        PIStepper(0.5, 0.01, 0.0, "not a function")


def test_public_surface_is_curated_and_documented():
    assert frac.__all__ == [
        "SOETable",
        "build_soe",
        "build_soe_gl",
        "ShortMemory",
        "MemorySpec",
        "RLIntegral",
        "RLCascade",
        "CaputoDerivative",
        "GLStepper",
        "PIStepper",
    ]
    for name in frac.__all__:
        obj = getattr(frac, name)
        if name != "MemorySpec":
            assert inspect.getdoc(obj), name
        if inspect.isclass(obj):
            for meth, fn in vars(obj).items():
                if not meth.startswith("_") and callable(fn):
                    assert inspect.getdoc(fn), f"{name}.{meth}"
