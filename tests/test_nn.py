"""MLP forward/backward, initialisation, storage and the Adamax and Adam optimisers.

Gradients are checked against central finite differences in float64 (relative error below
1e-6) on Hypothesis-drawn architectures, weights and inputs, for every layer type. The
forward pass is checked against a plain NumPy reference that forms the concatenation of the
side input explicitly. The optimisers are checked against hand-computed steps.
"""

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from refcla.agent.nn import (
    ACTIVATIONS,
    MLP,
    Adam,
    Adamax,
    Tape,
    all_finite,
    soft_update,
)

H = 1e-5  # finite-difference step
TOL = 1e-6  # relative error bound
FLOOR = 1e-3  # gradients below FLOOR * max(1, |loss|) are compared relative to that floor
KINK = 1e-3  # ReLU pre-activations closer to 0 than this are rejected (FD would cross the kink)


# -- plain NumPy reference -------------------------------------------------------------------


def act_fn(name, z):
    return {"relu": lambda v: np.maximum(v, 0.0), "tanh": np.tanh, "identity": lambda v: v}[name](z)


def reference_forward(weights, activations, x, side=None, side_layer=0):
    """Pre-activations and output, with the side input concatenated explicitly."""
    zs, h = [], x
    for l, ((w, b), a) in enumerate(zip(weights, activations, strict=True)):
        inp = np.concatenate([h, side], axis=1) if side is not None and l == side_layer else h
        z = inp @ w + b
        zs.append(z)
        h = act_fn(a, z)
    return zs, h


@st.composite
def nets(draw, must_have=None):
    """A random small MLP (float64), its inputs and an upstream gradient."""
    n_layers = draw(st.integers(1, 3))
    sizes = draw(st.lists(st.integers(1, 5), min_size=n_layers + 1, max_size=n_layers + 1))
    acts = draw(st.lists(st.sampled_from(ACTIVATIONS), min_size=n_layers, max_size=n_layers))
    if must_have is not None:
        acts[draw(st.integers(0, n_layers - 1))] = must_have
    side_dim = draw(st.integers(0, 3))
    side_layer = draw(st.integers(0, n_layers - 1))
    n = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    net = MLP(
        sizes,
        acts,
        rng,
        side_dim=side_dim,
        side_layer=side_layer,
        hidden_init=1.0,
        final_init=1.0,
    )
    x = rng.standard_normal((n, sizes[0]))
    side = rng.standard_normal((n, side_dim)) if side_dim else None
    g = rng.standard_normal((n, sizes[-1]))
    return net, x, side, g, rng


def relu_margin(net, x, side):
    zs, _ = reference_forward(net.weights(), net.activations, x, side, net.side_layer)
    m = [np.abs(z).min() for z, a in zip(zs, net.activations, strict=True) if a == "relu"]
    return min(m) if m else np.inf


def assert_fd(loss, array, analytic, coords):
    """Central differences of ``loss()`` w.r.t. ``array.flat[coords]`` vs ``analytic``:
    relative error below TOL, relative to max(|g|, FLOOR * max(1, |loss|))."""
    for i in coords:
        old = array.flat[i]
        array.flat[i] = old + H
        fp = loss()
        array.flat[i] = old - H
        fm = loss()
        array.flat[i] = old
        num = (fp - fm) / (2 * H)
        a = analytic.flat[i]
        # the quotient's own rounding error is about eps * |loss| / H, hence the floor
        err = abs(num - a) / max(abs(num), abs(a), FLOOR * max(1.0, abs(fp)))
        assert err < TOL, (i, num, a, err)


def coords_of(size, rng, k=24):
    return range(size) if size <= k else rng.choice(size, size=k, replace=False)


# -- gradients --------------------------------------------------------------------------------


@pytest.mark.parametrize("layer", ACTIVATIONS)
@given(data=st.data())
def test_backward_matches_finite_differences(layer, data):
    net, x, side, g, rng = data.draw(nets(must_have=layer))
    assume(relu_margin(net, x, side) > KINK)
    tape = net.tape(x.shape[0])
    net.forward(x, side, tape)
    grads = net.backward(tape, g, params=True, wrt_input=True, wrt_side=side is not None)
    p_grad, x_grad = grads.params.copy(), grads.input.copy()
    s_grad = None if side is None else grads.side.copy()
    scratch = net.tape(x.shape[0])

    def loss():
        return float(np.sum(net.forward(x, side, scratch) * g))

    assert_fd(loss, net.params, p_grad, coords_of(net.n_params, rng))
    assert_fd(loss, x, x_grad, range(x.size))
    if side is not None:
        assert_fd(loss, side, s_grad, range(side.size))


@given(nets())
def test_forward_matches_reference(args):
    net, x, side, _, _ = args
    _, ref = reference_forward(net.weights(), net.activations, x, side, net.side_layer)
    np.testing.assert_allclose(net.forward(x, side), ref, rtol=1e-12, atol=1e-12)


@given(nets())
def test_partial_backward_equals_full_and_skips_unneeded_work(args):
    """Asking only for d/d side stops at the side layer: no parameter gradient and no delta
    below the side layer is written, and the side gradient equals the full pass's."""
    net, x, side, g, _ = args
    assume(side is not None)
    tape = net.tape(x.shape[0])
    net.forward(x, side, tape)
    full = net.backward(tape, g, params=True, wrt_side=True).side.copy()
    tape.grad[...] = np.nan
    tape.gx[...] = np.nan
    for l in range(net.side_layer):
        tape.g[l][...] = np.nan
    part = net.backward(tape, g, params=False, wrt_side=True)
    assert part.params is None and part.input is None
    np.testing.assert_allclose(part.side, full, rtol=1e-13, atol=1e-15)
    assert np.isnan(tape.grad).all()
    assert np.isnan(tape.gx).all()
    for l in range(net.side_layer):
        assert np.isnan(tape.g[l]).all()


@given(nets(), st.integers(0, 2**32 - 1))
def test_forward_side_reuses_base(args, seed):
    net, x, side, g, _ = args
    assume(side is not None)
    new_side = np.random.default_rng(seed).standard_normal(side.shape)
    base = net.tape(x.shape[0])
    net.forward(x, side, base, keep_base=True)
    tape = net.tape(x.shape[0])
    out = net.forward_side(new_side, base, tape).copy()
    np.testing.assert_array_equal(out, net.forward(x, new_side))
    # and the side gradient through the re-used pass equals a fresh pass's
    fresh = net.tape(x.shape[0])
    net.forward(x, new_side, fresh)
    ref = net.backward(fresh, g, params=False, wrt_side=True).side
    np.testing.assert_array_equal(net.backward(tape, g, params=False, wrt_side=True).side, ref)
    with pytest.raises(ValueError, match="wrt_side"):
        net.backward(tape, g, params=True)


def test_relu_derivative_at_zero_is_zero():
    net = MLP.from_weights([(np.array([[1.0]]), np.array([0.0]))], ["relu"])
    tape = net.tape(1)
    net.forward(np.array([[0.0]]), tape=tape)
    grads = net.backward(tape, np.array([[1.0]]), wrt_input=True)
    assert grads.params[0] == 0 and grads.params[1] == 0 and grads.input[0, 0] == 0


# -- dtypes -------------------------------------------------------------------------------------


def test_float32_network_keeps_float32_everywhere():
    rng = np.random.default_rng(0)
    net = MLP(
        (4, 6, 5, 1), ("relu", "relu", "identity"), rng, side_dim=2, side_layer=1, dtype=np.float32
    )
    x = rng.standard_normal((3, 4)).astype(np.float32)
    s = rng.standard_normal((3, 2)).astype(np.float32)
    tape = net.tape(3)
    y = net.forward(x, s, tape, keep_base=True)
    grads = net.backward(tape, np.ones((3, 1), np.float32), wrt_input=True, wrt_side=True)
    tape2 = net.tape(3)
    net.forward_side(s, tape, tape2)
    arrays = [y, net.params, *grads]
    for t in (tape, tape2):
        for slot in Tape.__slots__:
            v = getattr(t, slot)
            arrays += v if isinstance(v, list) else [v]
    arrays = [a for a in arrays if isinstance(a, np.ndarray)]
    assert len(arrays) > 20
    assert all(a.dtype == np.float32 for a in arrays)
    with pytest.raises(TypeError, match="dtype float32"):
        net.forward(x.astype(np.float64), s)


def test_float32_init_equals_float64_init_rounded():
    a = MLP((3, 4, 2), ("relu", "tanh"), np.random.default_rng(5))
    b = MLP((3, 4, 2), ("relu", "tanh"), np.random.default_rng(5), dtype=np.float32)
    np.testing.assert_array_equal(b.params, a.params.astype(np.float32))


# -- initialisation and storage -----------------------------------------------------------------


def test_fan_in_and_final_layer_initialisation():
    net = MLP(
        (11, 400, 300, 1),
        ("relu", "relu", "identity"),
        np.random.default_rng(1),
        side_dim=1,
        side_layer=1,
    )
    (w0, b0), (w1, b1), (w2, b2) = net.weights()
    for w, b, bound in ((w0, b0, 1 / np.sqrt(11)), (w1, b1, 1 / np.sqrt(401))):
        assert np.abs(w).max() <= bound and np.abs(b).max() <= bound
        assert np.abs(w).max() > 0.95 * bound  # really uses the range
    assert np.abs(w2).max() <= 3e-3 and np.abs(b2).max() <= 3e-3
    assert np.abs(w2).max() > 2.5e-3
    custom = MLP(
        (3, 4, 2), ("relu", "tanh"), np.random.default_rng(1), hidden_init=0.5, final_init="fan_in"
    )
    (c0, _), (c1, _) = custom.weights()
    assert np.abs(c0).max() <= 0.5 and np.abs(c1).max() <= 0.5
    same = MLP(
        (11, 400, 300, 1),
        ("relu", "relu", "identity"),
        np.random.default_rng(1),
        side_dim=1,
        side_layer=1,
    )
    np.testing.assert_array_equal(same.params, net.params)


def test_init_draw_order_is_layer_by_layer_w_then_b():
    rng = np.random.default_rng(3)
    net = MLP((2, 3, 1), ("relu", "identity"), np.random.default_rng(3))
    w0 = rng.uniform(-1 / np.sqrt(2), 1 / np.sqrt(2), size=(2, 3))
    b0 = rng.uniform(-1 / np.sqrt(2), 1 / np.sqrt(2), size=3)
    w1 = rng.uniform(-3e-3, 3e-3, size=(3, 1))
    b1 = rng.uniform(-3e-3, 3e-3, size=1)
    np.testing.assert_array_equal(net.params, np.concatenate([w0.ravel(), b0, w1.ravel(), b1]))


def test_layout_views_and_round_trips():
    rng = np.random.default_rng(2)
    net = MLP((3, 4, 2), ("relu", "identity"), rng, side_dim=2, side_layer=1)
    assert net.layout() == [
        ("W0", 0, (3, 4)),
        ("b0", 12, (4,)),
        ("W1", 16, (6, 2)),
        ("b1", 28, (2,)),
    ]
    assert net.n_params == 30
    (w0, b0), (w1, b1) = net.weights()
    np.testing.assert_array_equal(net.params[12:16], b0)
    np.testing.assert_array_equal(net.params[16:28].reshape(6, 2), w1)
    mask = net.weight_mask()
    assert mask.sum() == 24 and mask[12:16].sum() == 0 and mask[28:].sum() == 0
    again = MLP.from_weights(net.weights(), net.activations, side_dim=2, side_layer=1)
    np.testing.assert_array_equal(again.params, net.params)
    flat = MLP.from_params(net.sizes, net.activations, net.get_params(), side_dim=2, side_layer=1)
    np.testing.assert_array_equal(flat.params, net.params)
    shared = MLP.from_params(
        net.sizes, net.activations, net.params, side_dim=2, side_layer=1, copy=False
    )
    net.params[0] = 42.0
    assert shared.params[0] == 42.0 and flat.params[0] != 42.0
    p = net.get_params()
    p[1] = -7.0
    net.set_params(p)
    assert net.weights()[0][0][0, 1] == -7.0


def test_constructor_and_call_validation():
    rng = np.random.default_rng(0)
    with pytest.raises(TypeError, match="rng"):
        MLP((2, 1), ("relu",), 0)
    with pytest.raises(ValueError, match="activations"):
        MLP((2, 1), ("sigmoid",), rng)
    with pytest.raises(ValueError, match="one per layer"):
        MLP((2, 3, 1), ("relu",), rng)
    with pytest.raises(ValueError, match="side_layer"):
        MLP((2, 3, 1), ("relu", "relu"), rng, side_dim=1, side_layer=2)
    with pytest.raises(ValueError, match="dtype"):
        MLP((2, 1), ("relu",), rng, dtype=np.float16)
    with pytest.raises(ValueError, match="final_init"):
        MLP((2, 1), ("relu",), rng, final_init=-1.0)
    net = MLP((2, 3, 1), ("relu", "identity"), rng, side_dim=1, side_layer=1)
    x = np.zeros((2, 2))
    with pytest.raises(ValueError, match="side must be given"):
        net.forward(x)
    with pytest.raises(ValueError, match="shape"):
        net.forward(np.zeros((2, 3)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="capacity"):
        net.forward(x, np.zeros((2, 1)), net.tape(1))
    other = MLP((2, 3, 1), ("relu", "identity"), rng)
    with pytest.raises(TypeError, match="architecture"):
        net.forward(x, np.zeros((2, 1)), other.tape(2))
    with pytest.raises(ValueError, match="forward pass of this network"):
        net.backward(net.tape(2), np.zeros((2, 1)))
    before = net.get_params()
    with pytest.raises(ValueError, match="shape"):
        net.set_params(np.zeros(3))
    np.testing.assert_array_equal(net.params, before)


# -- optimisers ---------------------------------------------------------------------------------


def test_adamax_hand_computed_step():
    # One coordinate, lr 0.1, beta1 0.9, beta2 0.999, eps 1e-8:
    # t=1, g=0.5: m = 0.05, u = 0.5, theta = 1 - 0.1/(1-0.9) * 0.05/(0.5+1e-8)
    # t=2, g=-0.25: m = 0.045 - 0.025 = 0.02, u = max(0.4995, 0.25) = 0.4995,
    #   theta -= 0.1/(1-0.81) * 0.02/(0.4995+1e-8)
    opt = Adamax(1, 0.1)
    theta = np.array([1.0])
    opt.step(theta, np.array([0.5]))
    t1 = 1 - 1.0 * 0.05 / (0.5 + 1e-8)
    assert theta[0] == pytest.approx(t1, rel=1e-15)
    assert opt.m[0] == pytest.approx(0.05, rel=1e-15) and opt.u[0] == 0.5
    opt.step(theta, np.array([-0.25]))
    assert opt.m[0] == pytest.approx(0.02, rel=1e-14) and opt.u[0] == pytest.approx(0.4995)
    assert theta[0] == pytest.approx(t1 - (0.1 / 0.19) * 0.02 / (0.4995 + 1e-8), rel=1e-14)
    assert opt.t == 2


def test_adam_hand_computed_step():
    # t=1, g=0.5, lr 0.1: m = 0.05, v = 0.00025, m_hat = 0.5, v_hat = 0.25,
    # theta = 1 - 0.1 * 0.5 / (0.5 + 1e-8)
    opt = Adam(1, 0.1)
    theta = np.array([1.0])
    opt.step(theta, np.array([0.5]))
    assert opt.m[0] == pytest.approx(0.05, rel=1e-15)
    assert opt.v[0] == pytest.approx(0.00025, rel=1e-15)
    assert theta[0] == pytest.approx(1 - 0.1 * 0.5 / (0.5 + 1e-8), rel=1e-14)
    # t=2, g=-0.25: m = 0.045 - 0.025 = 0.02, v = 0.00024975 + 0.0000625 = 0.00031225
    opt.step(theta, np.array([-0.25]))
    m_hat, v_hat = 0.02 / (1 - 0.81), 0.00031225 / (1 - 0.999**2)
    expect = 1 - 0.1 * 0.5 / (0.5 + 1e-8) - 0.1 * m_hat / (np.sqrt(v_hat) + 1e-8)
    assert theta[0] == pytest.approx(expect, rel=1e-13)


def adamax_reference(theta, m, u, grads, lr, b1, b2, eps, wd, mask):
    for t, g in enumerate(grads, start=1):
        g = g + wd * mask * theta
        m = b1 * m + (1 - b1) * g
        u = np.maximum(b2 * u, np.abs(g))
        theta = theta - lr / (1 - b1**t) * m / (u + eps)
    return theta, m, u


def adam_reference(theta, m, v, grads, lr, b1, b2, eps, wd, mask):
    for t, g in enumerate(grads, start=1):
        g = g + wd * mask * theta
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        theta = theta - lr * (m / (1 - b1**t)) / (np.sqrt(v / (1 - b2**t)) + eps)
    return theta, m, v


@pytest.mark.parametrize("kind", ["adamax", "adam"])
@given(
    size=st.integers(1, 20),
    steps=st.integers(1, 4),
    lr=st.floats(1e-5, 1e-1),
    b1=st.floats(0.0, 0.99),
    b2=st.floats(0.5, 0.9999),
    wd=st.sampled_from([0.0, 1e-2, 0.5]),
    seed=st.integers(0, 2**32 - 1),
)
def test_optimisers_match_their_formulas(kind, size, steps, lr, b1, b2, wd, seed):
    rng = np.random.default_rng(seed)
    theta0 = rng.standard_normal(size)
    grads = [rng.standard_normal(size) * 10.0 ** rng.integers(-3, 3) for _ in range(steps)]
    mask = (rng.random(size) < 0.7).astype(np.float64)
    cls, ref = (Adamax, adamax_reference) if kind == "adamax" else (Adam, adam_reference)
    opt = cls(size, lr, beta1=b1, beta2=b2, weight_decay=wd, decay_mask=mask)
    theta = theta0.copy()
    average = theta0.copy()
    avg_ref = theta0.copy()
    for g in grads:
        opt.step(theta, g, average=average, tau=0.3)
        avg_ref = 0.3 * theta + 0.7 * avg_ref
    t_ref, m_ref, s_ref = ref(theta0, 0.0 * theta0, 0.0 * theta0, grads, lr, b1, b2, 1e-8, wd, mask)
    np.testing.assert_allclose(theta, t_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(opt.m, m_ref, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(
        opt.state_dict()["u" if kind == "adamax" else "v"], s_ref, rtol=1e-12, atol=1e-300
    )
    np.testing.assert_allclose(average, avg_ref, rtol=1e-12, atol=1e-15)
    assert opt.t == steps


@pytest.mark.parametrize("cls", [Adamax, Adam])
def test_float32_optimiser_computes_in_float32(cls):
    rng = np.random.default_rng(0)
    theta = rng.standard_normal(50).astype(np.float32)
    g = rng.standard_normal(50).astype(np.float32)
    opt = cls(50, 1e-3, dtype=np.float32)
    t64 = theta.astype(np.float64)
    opt.step(theta, g)
    assert theta.dtype == opt.m.dtype == np.float32
    ref = cls(50, 1e-3)
    ref.step(t64, g.astype(np.float64))
    np.testing.assert_allclose(theta, t64, rtol=1e-6)
    with pytest.raises(TypeError, match="float32"):
        opt.step(theta.astype(np.float64), g)


def test_optimiser_state_dict_round_trip_and_validation():
    rng = np.random.default_rng(0)
    opt = Adamax(5, 1e-3)
    theta = rng.standard_normal(5)
    for _ in range(3):
        opt.step(theta, rng.standard_normal(5))
    state = opt.state_dict()
    other = Adamax(5, 1e-3)
    other.load_state_dict(state)
    g = rng.standard_normal(5)
    a, b = theta.copy(), theta.copy()
    opt.step(a, g)
    other.step(b, g)
    np.testing.assert_array_equal(a, b)
    fresh = Adamax(5, 1e-3)
    with pytest.raises(ValueError, match="shape"):
        fresh.load_state_dict({"m": np.zeros(4), "u": np.zeros(5), "t": np.int64(1)})
    assert fresh.t == 0 and not fresh.m.any()
    with pytest.raises(ValueError, match="lr"):
        Adamax(5, -1.0)
    with pytest.raises(ValueError, match="tau"):
        opt.step(a, g, average=b, tau=2.0)


@pytest.mark.parametrize("cls", [Adamax, Adam])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_moments_of_a_dead_coordinate_reach_zero(cls, dtype):
    """With beta1 = 0.9 the smallest subnormal times 0.9 rounds back to itself: without the
    flush, m of a coordinate whose gradient stays 0 would be stuck at 2^-149 (2^-1074)."""
    opt = cls(2, 1e-3, dtype=dtype)
    theta = np.ones(2, dtype)
    opt.step(theta, np.array([1.0, 1.0], dtype))
    zero = np.array([0.0, 1.0], dtype)
    steps = 900 if dtype == np.float32 else 7200  # 0.1 * 0.9**t < 2**-126 (2**-1022)
    for _ in range(steps):
        opt.step(theta, zero)
    assert opt.m[0] == 0.0 and opt.m[1] != 0.0
    tiny = np.finfo(dtype).tiny
    for moment in (opt.m, opt.state_dict()["u" if cls is Adamax else "v"]):
        assert not np.any((moment != 0) & (np.abs(moment) < tiny))
    stuck = dtype(np.finfo(dtype).smallest_subnormal)
    assert dtype(0.9) * stuck == stuck  # why the flush is needed


def test_soft_update_and_all_finite():
    t = np.array([1.0, 2.0, 3.0])
    s = np.array([3.0, 2.0, 1.0])
    soft_update(t, s, 0.25)
    np.testing.assert_array_equal(t, 0.25 * s + 0.75 * np.array([1.0, 2.0, 3.0]))
    soft_update(t, s, 1.0)
    np.testing.assert_array_equal(t, s)
    with pytest.raises(ValueError, match="tau"):
        soft_update(t, s, 1.5)
    assert all_finite(t)
    t[1] = np.inf
    assert not all_finite(t)
    t[1] = np.nan
    assert not all_finite(t.astype(np.float32))


def test_unchecked_methods_equal_the_checked_ones():
    rng = np.random.default_rng(0)
    net = MLP((3, 5, 4, 1), ("relu", "tanh", "identity"), rng, side_dim=2, side_layer=1)
    x, side = rng.standard_normal((6, 3)), rng.standard_normal((6, 2))
    checked, unchecked = net.tape(6), net.tape(6)
    y = net.forward(x, side, checked, keep_base=True).copy()
    np.testing.assert_array_equal(net.forward_unchecked(x, side, unchecked, True), y)
    g = rng.standard_normal((6, 1))
    grads = net.backward(checked, g, wrt_input=True, wrt_side=True)
    net.backward_unchecked(unchecked, g, True, True, True)
    np.testing.assert_array_equal(unchecked.grad, grads.params)
    np.testing.assert_array_equal(unchecked.gx[:6], grads.input)
    np.testing.assert_array_equal(unchecked.gside[:6], grads.side)
    new_side = rng.standard_normal((6, 2))
    a, b = net.tape(6), net.tape(6)
    np.testing.assert_array_equal(
        net.forward_side_unchecked(new_side, unchecked, b), net.forward_side(new_side, checked, a)
    )
    for cls in (Adamax, Adam):
        one, two = cls(5, 1e-2), cls(5, 1e-2)
        p1, p2 = np.ones(5), np.ones(5)
        avg1, avg2 = np.zeros(5), np.zeros(5)
        grad = rng.standard_normal(5)
        one.step(p1, grad, average=avg1, tau=0.1)
        two.step_unchecked(p2, grad, avg2, 0.1)
        np.testing.assert_array_equal(p1, p2)
        np.testing.assert_array_equal(avg1, avg2)
        assert one.t == two.t == 1
        assert one.moments[0] is one.m and np.array_equal(one.moments[1], two.moments[1])
