"""The kernels of ``refcla.agent.nn_kernels``: compiled == uncompiled, and their semantics.

Every kernel runs compiled and through ``py_func`` on the same Hypothesis-drawn inputs, in
float64 and float32, and the two results must be bit-identical. Each is also compared with a
plain NumPy statement of what it computes.
"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from refcla.agent.nn_kernels import (
    nn_adam_step,
    nn_adamax_step,
    nn_all_finite,
    nn_bias_relu,
    nn_outer_relu_backward,
    nn_relu_backward,
    nn_side_bias_relu,
    nn_soft_update,
)

pytestmark = pytest.mark.kernel

DTYPES = [np.float64, np.float32]


def py(kernel):
    """The uncompiled kernel (the kernel itself when NUMBA_DISABLE_JIT=1)."""
    return getattr(kernel, "py_func", kernel)


def both(kernel, make_args):
    """Run the compiled and the uncompiled kernel on fresh copies of the same arguments."""
    a, b = make_args(), make_args()
    ra = kernel(*a)
    rb = py(kernel)(*b)
    return a, b, ra, rb


def assert_same(xs, ys):
    for x, y in zip(xs, ys, strict=True):
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
            assert x.dtype == y.dtype


shapes = st.tuples(st.integers(1, 5), st.integers(1, 7))
seeds = st.integers(0, 2**32 - 1)


@pytest.mark.parametrize("dtype", DTYPES)
@given(shape=shapes, seed=seeds)
def test_bias_relu(dtype, shape, seed):
    rng = np.random.default_rng(seed)
    z = rng.standard_normal(shape).astype(dtype)
    b = rng.standard_normal(shape[1]).astype(dtype)
    z[0, 0] = np.nan
    a, c, _, _ = both(nn_bias_relu, lambda: (z.copy(), b))
    assert_same(a, c)
    expect = z + b
    expect = np.where(expect < 0, 0, expect)
    np.testing.assert_array_equal(a[0], expect)
    assert np.isnan(a[0][0, 0])  # NaN propagates


@pytest.mark.parametrize("dtype", DTYPES)
@given(shape=shapes, d=st.integers(0, 3), seed=seeds, in_place=st.booleans())
def test_side_bias_relu(dtype, shape, d, seed, in_place):
    rng = np.random.default_rng(seed)
    n, m = shape
    base = rng.standard_normal(shape).astype(dtype)
    side = rng.standard_normal((n, d)).astype(dtype)
    ws = rng.standard_normal((d, m)).astype(dtype)
    b = rng.standard_normal(m).astype(dtype)

    def args():
        p = base.copy()
        return (p, side, ws, b, p if in_place else np.empty_like(p))

    a, c, _, _ = both(nn_side_bias_relu, args)
    assert_same(a, c)
    expect = base.copy()
    for k in range(d):
        expect = expect + side[:, k : k + 1] * ws[k]
    expect = expect + b
    np.testing.assert_array_equal(a[4], np.where(expect < 0, 0, expect))


@pytest.mark.parametrize("dtype", DTYPES)
@given(shape=shapes, seed=seeds, with_bias=st.booleans())
def test_relu_backward(dtype, shape, seed, with_bias):
    rng = np.random.default_rng(seed)
    g = rng.standard_normal(shape).astype(dtype)
    h = np.maximum(rng.standard_normal(shape), 0).astype(dtype)
    a, c, _, _ = both(nn_relu_backward, lambda: (g.copy(), h, np.zeros(shape[1], dtype), with_bias))
    assert_same(a, c)
    masked = np.where(h > 0, g, 0)
    np.testing.assert_array_equal(a[0], masked)
    if with_bias:
        np.testing.assert_allclose(a[2], masked.sum(axis=0), rtol=1e-5, atol=1e-6)
    else:
        assert not a[2].any()


@pytest.mark.parametrize("dtype", DTYPES)
@given(shape=shapes, seed=seeds, with_bias=st.booleans())
def test_outer_relu_backward(dtype, shape, seed, with_bias):
    rng = np.random.default_rng(seed)
    n, m = shape
    gcol = rng.standard_normal(n).astype(dtype)
    wrow = rng.standard_normal(m).astype(dtype)
    h = np.maximum(rng.standard_normal(shape), 0).astype(dtype)
    a, c, _, _ = both(
        nn_outer_relu_backward,
        lambda: (gcol, wrow, h, np.empty(shape, dtype), np.zeros(m, dtype), with_bias),
    )
    assert_same(a, c)
    expect = np.where(h > 0, gcol[:, None] * wrow[None, :], 0)
    np.testing.assert_array_equal(a[3], expect)
    if with_bias:
        np.testing.assert_allclose(a[4], expect.sum(axis=0), rtol=1e-5, atol=1e-6)


def optimiser_args(kernel, dtype, size, seed, wd, with_average):
    rng = np.random.default_rng(seed)
    s = np.dtype(dtype).type
    theta = rng.standard_normal(size).astype(dtype)
    grad = rng.standard_normal(size).astype(dtype)
    m = (0.1 * rng.standard_normal(size)).astype(dtype)
    second = np.abs(rng.standard_normal(size)).astype(dtype)
    tiny = np.finfo(dtype).tiny
    m[::3] = tiny * rng.uniform(0, 2, m[::3].size)  # around the flush threshold
    m[1::5] = np.nan
    second[::4] = tiny * rng.uniform(0, 2, second[::4].size)
    mask = (rng.random(size) < 0.5).astype(dtype)
    avg = rng.standard_normal(size).astype(dtype)
    tail = (s(wd), mask, avg, s(0.01), s(0.99), with_average, s(np.finfo(dtype).tiny))
    if kernel is nn_adamax_step:
        head = (s(1e-3), s(0.9), s(0.1), s(0.999), s(1e-8))
    else:
        head = (s(1e-3), s(0.9), s(0.1), s(0.999), s(0.001), s(1e-8), s(0.05))
    return lambda: (
        theta.copy(),
        grad,
        m.copy(),
        second.copy(),
        *head,
        *tail[:2],
        tail[2].copy(),
        *tail[3:],
    )


@pytest.mark.parametrize("kernel", [nn_adamax_step, nn_adam_step])
@pytest.mark.parametrize("dtype", DTYPES)
@given(
    size=st.integers(1, 40),
    seed=seeds,
    wd=st.sampled_from([0.0, 0.01]),
    with_average=st.booleans(),
)
def test_optimiser_kernels(kernel, dtype, size, seed, wd, with_average):
    a, c, _, _ = both(kernel, optimiser_args(kernel, dtype, size, seed, wd, with_average))
    assert_same(a, c)
    assert all(x.dtype == dtype for x in a if isinstance(x, np.ndarray))
    tiny = np.finfo(dtype).tiny
    for moment in (a[2], a[3]):  # no subnormal survives, NaN is kept
        assert not np.any((moment != 0) & (np.abs(moment) < tiny))
    assert np.isnan(a[2][1::5]).all()


@pytest.mark.parametrize("dtype", DTYPES)
@given(size=st.integers(1, 40), seed=seeds, tau=st.floats(0, 1))
def test_soft_update(dtype, size, seed, tau):
    rng = np.random.default_rng(seed)
    s = np.dtype(dtype).type
    t = rng.standard_normal(size).astype(dtype)
    src = rng.standard_normal(size).astype(dtype)
    a, c, _, _ = both(nn_soft_update, lambda: (t.copy(), src, s(tau), s(1 - tau)))
    assert_same(a, c)
    np.testing.assert_array_equal(a[0], s(tau) * src + s(1 - tau) * t)


@pytest.mark.parametrize("dtype", DTYPES)
@given(
    size=st.integers(1, 40),
    seed=seeds,
    bad=st.sampled_from([None, np.nan, np.inf, -np.inf]),
)
def test_all_finite(dtype, size, seed, bad):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(size).astype(dtype) * dtype(1e30)
    if bad is not None:
        x[rng.integers(size)] = bad
    expect = bool(np.isfinite(x).all())
    big = np.dtype(dtype).type(np.finfo(dtype).max)
    assert nn_all_finite(x, big) == expect
    assert py(nn_all_finite)(x, big) == expect


def float32_calls():
    """One float32 call of every kernel (all branches typed)."""
    f = np.float32
    z = np.ones((2, 3), f)
    v = np.ones(3, f)
    s = f(0.5)
    yield nn_bias_relu, (z.copy(), v)
    yield nn_side_bias_relu, (z.copy(), np.ones((2, 1), f), np.ones((1, 3), f), v, z.copy())
    yield nn_relu_backward, (z.copy(), z, v.copy(), True)
    yield nn_outer_relu_backward, (v[:2].copy(), v, z, z.copy(), v.copy(), True)
    head = {nn_adamax_step: (s, s, s, s, s), nn_adam_step: (s, s, s, s, s, s, s)}
    for kernel, scalars in head.items():
        yield kernel, (v.copy(), v, v.copy(), v.copy(), *scalars, s, v, v.copy(), s, s, True, s)
    yield nn_soft_update, (v.copy(), v, s, s)
    yield nn_all_finite, (v, s)


@pytest.mark.skipif(not hasattr(nn_bias_relu, "overloads"), reason="needs compiled kernels")
def test_float32_kernels_infer_no_float64():
    """Numba's type inference of every float32 kernel has no float64 variable: a literal
    such as ``0 if v < 0 else v`` would unify float32 with int to float64 and silently run
    the rest of the kernel in float64."""
    from numba import njit, typeof

    for kernel, args in float32_calls():
        fresh = njit(error_model="numpy")(kernel.py_func)  # cached code has no annotations
        fresh(*args)
        typemap = fresh.overloads[tuple(typeof(a) for a in args)].type_annotation.typemap
        wide = {name: str(t) for name, t in typemap.items() if "float64" in str(t)}
        assert not wide, (kernel.__name__, wide)
