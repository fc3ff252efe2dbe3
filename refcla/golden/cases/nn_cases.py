"""Generators of the memory, network, optimiser, noise and DDPG cases.

Weights, inputs and draws come from :class:`~refcla.golden.build.Draws`, so a port gets
every number it needs from the file; no random generator is involved on its side.
Network cases use small layers (the paper's 400 and 300 change nothing in the
arithmetic and would make the files large).
"""

from __future__ import annotations

import numpy as np

from refcla.golden.build import CaseFile, Draws

__all__ = ["build_memory", "build_networks", "build_optimizers", "build_noise", "build_ddpg"]

#: Tolerances of float outputs that go through matrix products (BLAS may sum in any order).
_MATMUL_RTOL = 1e-9
_MATMUL_ATOL = 1e-12


# --------------------------------------------------------------------------- memory


def build_memory() -> CaseFile:
    """Eq. (10) and Table I, including the paper's 1,920 KB and 134 KB."""
    f = CaseFile(
        unit="memory",
        algorithm="memory accounting in double-precision words",
        paper_ref=["Eq. (10)", "Table I", "Sec. III-B"],
        description=(
            "Words of 8 bytes, 1 KB = 1000 B. A record is 2 obs_dim + act_dim + 1 words "
            "(s, a, r, s' without a done flag). N_Extra = S ceil(log2 N) / 64 + N + S for "
            "per+cla (refcla's reading of the garbled Eq. (10), decision C16; leaving out the "
            "boundary term S, the eq10 convention, gives 133,820 B, also about 134 KB), 0 "
            "for the other schemes. Table I: memory N + N_Extra / W transitions, (1 + phi) N "
            "inferences and phi N sorted elements per N steps."
        ),
        notes={
            "Paper1920KB": "IDP, PER with M = 10000: 10000 * 24 * 8 = 1,920,000 B (Sec. III-B).",
            "Paper134KB": "IDP, PER + CLA with N = 669, S = 16: 128,448 + 5,500 = 133,948 B.",
            "RecordWords": "A record is 10 words (IP) or 24 (IDP): no done flag is counted.",
            "CeilLog2": "ceil(log2 N) at and around a power of two (1024 -> 10, 1025 -> 11), "
            "and N = 1 (0 bits).",
            "PhiTableI": "phi < 1: (1 + phi) N inferences and phi N sorted elements.",
            "EqualMemory": "The PER capacity M of equal memory, rounded to the nearest record.",
            "OtherScheme": "Schemes other than per+cla have no N_Extra.",
        },
    )
    g = f.group("memory", {"n_segments": 16}, "S = 16")
    idp, ip = "inverted_double_pendulum", "inverted_pendulum"
    g.add(
        "IDP, PER, M = 10000",
        ["Paper1920KB", "RecordWords", "OtherScheme"],
        {"task": idp, "scheme": "per", "capacity": 10000, "phi": 1.0},
    )
    g.add(
        "IDP, PER + CLA, N = 669",
        ["Paper134KB", "RecordWords", "EqualMemory"],
        {"task": idp, "scheme": "per+cla", "capacity": 669, "phi": 1.0},
    )
    g.add(
        "IP, PER + CLA, N = 1000",
        ["RecordWords", "EqualMemory"],
        {"task": ip, "scheme": "per+cla", "capacity": 1000, "phi": 1.0},
    )
    for n in (1024, 1025, 1):
        g.add(
            f"IP, PER + CLA, N = {n}",
            ["CeilLog2"],
            {"task": ip, "scheme": "per+cla", "capacity": n, "phi": 1.0},
        )
    g.add(
        "IDP, PER + CLA, N = 669, phi = 0.5",
        ["PhiTableI", "Paper134KB"],
        {"task": idp, "scheme": "per+cla", "capacity": 669, "phi": 0.5},
    )
    g.add(
        "IP, per+smallest, N = 1000",
        ["OtherScheme"],
        {"task": ip, "scheme": "per+smallest", "capacity": 1000, "phi": 1.0},
    )
    return f


# --------------------------------------------------------------------------- networks


def _layers(d: Draws, sizes: list[int], side_dim: int, side_layer: int) -> tuple[list, list]:
    weights, biases = [], []
    for layer in range(len(sizes) - 1):
        fan_in = sizes[layer] + (side_dim if layer == side_layer else 0)
        scale = 1.0 / np.sqrt(fan_in)
        weights.append(
            d.uniforms(fan_in * sizes[layer + 1], -scale, scale).reshape(fan_in, sizes[layer + 1])
        )
        biases.append(d.uniforms(sizes[layer + 1], -scale, scale))
    return weights, biases


def build_networks() -> CaseFile:
    """MLP forward and backward: outputs, input and parameter gradients, ∂Q/∂a."""
    f = CaseFile(
        unit="networks",
        algorithm="multilayer perceptron forward and backward pass",
        paper_ref=["Eq. (3)", "Eq. (5)", "Sec. III-A"],
        description=(
            "z = [h, s] W_l + b_l, h = act(z); s is the side input at side_layer (its rows are "
            "the last side_dim rows of W_l); relu'(0) = 0. grad_out is d loss / d output; the "
            "outputs are y, grad_x, grad_side and the parameter gradients per layer. Float "
            "outputs go through matrix products: rtol 1e-9, atol 1e-12."
        ),
        notes={
            "ActorShape": "An actor: ReLU hidden layers, tanh output.",
            "CriticActionAtLayer1": "A critic whose action enters at the second layer "
            "(original DDPG): the side rows sit at the end of W_1.",
            "CriticActionAtInput": "A critic whose action is concatenated to the observation.",
            "DqDa": "grad_out = 1 on a critic: grad_side is dQ/da, the actor's Eq. (5) input.",
            "ReluAtZero": "Inputs that put pre-activations exactly at 0: relu'(0) must be 0.",
            "BatchOfOne": "A batch of one row.",
        },
    )
    d = Draws(0x5EED0007)
    g = f.group("mlp")
    w, b = _layers(d, [4, 8, 6, 1], 0, 0)
    x = d.normals(20).reshape(5, 4)
    g.add(
        "actor 4 -> 8 -> 6 -> 1 (relu, relu, tanh)",
        ["ActorShape"],
        {
            "weights": w,
            "biases": b,
            "activations": ["relu", "relu", "tanh"],
            "side_dim": 0,
            "side_layer": 0,
            "x": x,
            "side": np.zeros((5, 0)),
            "grad_out": d.normals(5).reshape(5, 1),
        },
        atol=_MATMUL_ATOL,
        rtol=_MATMUL_RTOL,
    )
    w, b = _layers(d, [4, 8, 6, 1], 1, 1)
    g.add(
        "critic (obs 4, act 1 at layer 1) with dL/dQ = 1",
        ["CriticActionAtLayer1", "DqDa"],
        {
            "weights": w,
            "biases": b,
            "activations": ["relu", "relu", "identity"],
            "side_dim": 1,
            "side_layer": 1,
            "x": d.normals(24).reshape(6, 4),
            "side": d.normals(6).reshape(6, 1),
            "grad_out": np.ones((6, 1)),
        },
        atol=_MATMUL_ATOL,
        rtol=_MATMUL_RTOL,
    )
    w, b = _layers(d, [11, 7, 5, 1], 1, 0)
    g.add(
        "critic (obs 11, act 1 at the input)",
        ["CriticActionAtInput", "DqDa", "BatchOfOne"],
        {
            "weights": w,
            "biases": b,
            "activations": ["relu", "relu", "identity"],
            "side_dim": 1,
            "side_layer": 0,
            "x": d.normals(11).reshape(1, 11),
            "side": np.array([[0.5]]),
            "grad_out": np.ones((1, 1)),
        },
        atol=_MATMUL_ATOL,
        rtol=_MATMUL_RTOL,
    )
    w = [np.array([[1.0, -1.0, 0.5], [0.0, 1.0, -0.5]]), np.array([[1.0], [2.0], [3.0]])]
    b = [np.array([0.0, 0.0, 0.0]), np.array([0.0])]
    g.add(
        "pre-activations exactly 0 in some units",
        ["ReluAtZero"],
        {
            "weights": w,
            "biases": b,
            "activations": ["relu", "identity"],
            "side_dim": 0,
            "side_layer": 0,
            "x": np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]]),
            "side": np.zeros((3, 0)),
            "grad_out": np.ones((3, 1)),
        },
    )
    return f


def build_optimizers() -> CaseFile:
    """Adamax and Adam steps."""
    f = CaseFile(
        unit="optimizers",
        algorithm="Adamax and Adam parameter updates",
        paper_ref=["Sec. III-A"],
        description=(
            "Steps t = 1, 2, ... from zero moments with the given gradients (plus "
            "weight_decay * decay_mask * theta). Adamax (Kingma & Ba 2015, Alg. 2): "
            "m = b1 m + (1-b1) g, u = max(b2 u, |g|), theta -= lr/(1-b1^t) * m/(u + eps), eps "
            "in the denominator as TensorFlow/Keras (the adamax_eps convention: PyTorch takes "
            "u = max(b2 u, |g| + eps), Kingma & Ba have no eps); second is that u. Adam "
            "(Alg. 1): theta -= (lr/(1-b1^t)) m / (sqrt(v)/sqrt(1-b2^t) + eps). Element-wise "
            "arithmetic: rtol 1e-12."
        ),
        notes={
            "Adamax": "The paper's optimiser.",
            "Adam": "The common alternative.",
            "ZeroGradient": "A coordinate whose gradient is always 0: m = 0, so it stays put "
            "under every placement of eps, and a port that divides m by u without eps must "
            "not produce 0/0 there; its u stays 0 with eps in the denominator, and is eps "
            "when eps goes inside the max (PyTorch), which only second shows.",
            "BiasCorrection": "Several steps: the bias correction 1 - b1^t changes each step.",
            "WeightDecay": "Coupled L2 decay on the masked coordinates (the weights).",
        },
    )
    d = Draws(0x5EED0008)
    common = {"lr": 1e-3, "beta1": 0.9, "beta2": 0.999, "eps": 1e-8}
    for kind, flag in (("adamax", "Adamax"), ("adam", "Adam")):
        g = f.group("optimizer_step", {"kind": kind, **common}, kind)
        grads = d.normals(3 * 6).reshape(3, 6)
        grads[:, 2] = 0.0
        g.add(
            f"three {kind} steps, coordinate 2 never has a gradient",
            [flag, "ZeroGradient", "BiasCorrection"],
            {"weight_decay": 0.0, "decay_mask": np.ones(6), "params": d.normals(6), "grads": grads},
            rtol=1e-12,
        )
        g.add(
            f"one {kind} step with weight decay 1e-2 on the first four coordinates",
            [flag, "WeightDecay"],
            {
                "weight_decay": 1e-2,
                "decay_mask": np.array([1.0, 1, 1, 1, 0, 0]),
                "params": d.normals(6),
                "grads": d.normals(6).reshape(1, 6),
            },
            rtol=1e-12,
        )
    return f


def build_noise() -> CaseFile:
    """Ornstein–Uhlenbeck exploration noise from given normals."""
    f = CaseFile(
        unit="noise",
        algorithm="Ornstein-Uhlenbeck exploration noise",
        paper_ref=["Alg. 1 l. 6", "Alg. 1 l. 9", "Sec. III-A"],
        description=(
            "x_0 = mu; x_{k+1} = x_k + theta (mu - x_k) dt + sigma sqrt(dt) z_k with the given "
            "standard normals z_k, evaluated in that order. rtol 1e-12."
        ),
        notes={
            "DdpgParameters": "theta 0.15, sigma 0.2, dt 1e-2 (original DDPG).",
            "NonZeroMean": "mu != 0: the process reverts to mu.",
            "TwoDimensions": "Two action dimensions share the process parameters.",
        },
    )
    d = Draws(0x5EED0009)
    g = f.group("ou_noise", {"theta": 0.15, "sigma": 0.2, "dt": 1e-2}, "original DDPG")
    g.add(
        "100 steps of a 1-D process",
        ["DdpgParameters"],
        {"mu": np.zeros(1), "normals": d.normals(100).reshape(100, 1)},
        rtol=1e-12,
        atol=1e-15,
    )
    g.add(
        "20 steps, 2-D, mu = (0.5, -1)",
        ["NonZeroMean", "TwoDimensions"],
        {"mu": np.array([0.5, -1.0]), "normals": d.normals(40).reshape(20, 2)},
        rtol=1e-12,
        atol=1e-15,
    )
    return f


# --------------------------------------------------------------------------- DDPG


def _flat_net(
    d: Draws, sizes: list[int], side_dim: int, side_layer: int, final: float
) -> np.ndarray:
    parts = []
    for layer in range(len(sizes) - 1):
        fan_in = sizes[layer] + (side_dim if layer == side_layer else 0)
        scale = final if layer == len(sizes) - 2 else 1.0 / np.sqrt(fan_in)
        parts.append(d.uniforms(fan_in * sizes[layer + 1], -scale, scale))
        parts.append(d.uniforms(sizes[layer + 1], -scale, scale))
    return np.concatenate(parts)


def build_ddpg() -> CaseFile:
    """One full DDPG update from given weights, batch and IS weights."""
    f = CaseFile(
        unit="ddpg",
        algorithm="one DDPG update: TD errors, critic and actor steps, soft target updates",
        paper_ref=["Eq. (3)", "Eq. (4)", "Eq. (5)", "Alg. 1 l. 19", "Alg. 1 l. 20", "Alg. 1 l. 23"],
        description=(
            "Flat parameter vectors: each network's layers in order, W_l (fan_in x width, C "
            "order) then b_l; the critic's action rows are the last rows of the W of "
            "action_layer. Actor: ReLU layers, bound * tanh output; critic: ReLU layers, "
            "linear output. delta = r + gamma (1 - done) Q'(s', mu'(s')) - Q(s, a); one "
            "optimiser step on the critic loss (1/K) sum w delta^2, then one on the actor "
            "loss -(1/K) sum Q(s, mu(s)) with the updated critic, then theta' <- tau theta + "
            "(1 - tau) theta' for both pairs. The new parameters go through matrix products "
            "and an optimiser step: rtol 1e-9, atol 1e-12."
        ),
        notes={
            "PaperHyperparameters": "Critic lr 1e-3, actor lr 1e-4, gamma 0.99, tau 1e-2, "
            "Adamax (Sec. III-A), action at the critic's second layer.",
            "Termination": "Some transitions are terminations (done = 1): no bootstrap.",
            "ISWeights": "Unequal IS weights scale each sample's critic loss (Alg. 1 l. 19).",
            "TargetsDiffer": "Target networks differ from the networks, as after training.",
            "SoftUpdateActor": "The actor target moves toward the actor, not the critic "
            "(Alg. 1 l. 23 prints theta^Q: a typo).",
            "Adam": "Adam instead of Adamax.",
            "ActionAtInput": "The critic takes the action with the observation.",
            "WeightDecay": "Critic L2 weight decay 1e-2 (original DDPG) on the weights only.",
        },
    )
    d = Draws(0x5EED000A)
    base = {
        "obs_dim": 4,
        "act_dim": 1,
        "action_bound": 3.0,
        "hidden": np.array([8, 6]),
        "actor_lr": 1e-4,
        "critic_lr": 1e-3,
        "gamma": 0.99,
        "tau": 1e-2,
        "critic_weight_decay": 0.0,
        "action_layer": 1,
        "optimizer": "adamax",
    }
    g = f.group("ddpg_update")

    def case(config: dict, targets_differ: bool, K: int = 8) -> dict:  # noqa: N803
        obs_dim, act_dim = config["obs_dim"], config["act_dim"]
        h1, h2 = (int(h) for h in config["hidden"])
        layer = config["action_layer"]
        actor = _flat_net(d, [obs_dim, h1, h2, act_dim], 0, 0, 3e-3)
        critic = _flat_net(d, [obs_dim, h1, h2, 1], act_dim, layer, 3e-3)
        params = {"actor": actor, "critic": critic}
        if targets_differ:
            params["actor_target"] = actor + d.normals(actor.size) * 1e-2
            params["critic_target"] = critic + d.normals(critic.size) * 1e-2
        else:
            params["actor_target"] = actor.copy()
            params["critic_target"] = critic.copy()
        done = np.zeros(K, dtype=bool)
        done[::3] = True
        batch = {
            "obs": d.normals(K * obs_dim).reshape(K, obs_dim),
            "act": d.uniforms(K * act_dim, -3.0, 3.0).reshape(K, act_dim),
            "rew": d.uniforms(K, 0.0, 1.0),
            "next_obs": d.normals(K * obs_dim).reshape(K, obs_dim),
            "done": done,
        }
        return {
            "config": config,
            "params": params,
            "batch": batch,
            "is_weights": d.uniforms(K, 0.2, 1.0),
        }

    tol = {"atol": _MATMUL_ATOL, "rtol": _MATMUL_RTOL}
    g.add(
        "paper hyper-parameters, small layers, K = 8",
        ["PaperHyperparameters", "Termination", "ISWeights", "TargetsDiffer", "SoftUpdateActor"],
        case(base, True),
        **tol,
    )
    g.add(
        "right after initialisation (targets equal the networks)",
        ["PaperHyperparameters", "Termination", "ISWeights"],
        case(base, False),
        **tol,
    )
    g.add(
        "Adam",
        ["Adam", "TargetsDiffer", "SoftUpdateActor"],
        case({**base, "optimizer": "adam"}, True),
        **tol,
    )
    g.add(
        "action at the critic's input, critic weight decay 1e-2",
        ["ActionAtInput", "WeightDecay", "TargetsDiffer"],
        case({**base, "action_layer": 0, "critic_weight_decay": 1e-2}, True),
        **tol,
    )
    idp = {**base, "obs_dim": 11, "action_bound": 1.0, "hidden": np.array([16, 12])}
    g.add(
        "IDP shapes (obs 11, bound 1), K = 16",
        ["PaperHyperparameters", "Termination", "ISWeights", "TargetsDiffer"],
        case(idp, True, K=16),
        **tol,
    )
    return f
