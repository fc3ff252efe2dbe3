"""Generators of the stream cases: a few hundred steps through one replay object.

The other replay units take their state as input, so some bugs of a port's *object*
cannot show in them: β advanced per sampled transition instead of per mini-batch (the
``beta`` unit takes n), priorities from squared TD errors (the units take the
priorities' TD errors as given), pointers that do not persist from one mini-batch to
the next (``classification_swap`` takes S_Ptr as input). A ``replay_stream`` case drives
the port's own buffer through add, segmentation, sample and update, from given
uniforms and TD errors, and checks β, the sampled indices, the IS weights, every
priority, and for PER + CLA every segmentation, swap, pointer and label, after every
mini-batch.
"""

from __future__ import annotations

import numpy as np

from refcla.golden.build import CaseFile, Draws

__all__ = ["build_stream"]

_NOTES = {
    "Stream": "A few hundred steps through one buffer object: add, (Alg. 2), sample, update.",
    "BetaPerBatch": "beta advances once per mini-batch, min(end, start + increment * b); a "
    "port that advances it per sampled transition (b * K) gets other betas and weights.",
    "BetaCap": "The schedule reaches its end inside the stream: beta stays exactly end.",
    "AbsTdPriority": "Signed TD errors, some above 1 and some below: priorities are "
    "|delta| + eps (Eq. (6)); squared TD errors give other priorities, indices and weights.",
    "NewItemMaxPriority": "Every step adds a transition with the maximum priority while "
    "earlier ones are lowered and overwritten.",
    "WritePosition": "FIFO writes wrap around the buffer several times; each write address "
    "and every priority after it are checked.",
    "BatchNorm": "IS weights normalised by the batch maximum.",
    "GlobalNorm": "IS weights normalised by the global maximum (min tree).",
    "NonPowerOfTwo": "Capacity not a power of two.",
    "Segmentation": "Alg. 2 runs after every write to address N - 1, from the given |delta| "
    "of the n most recent transitions; boundaries, lengths and lists are checked each time.",
    "PointerPersistence": "S_Ptr_s carries over from one mini-batch to the next and is reset "
    "only by Alg. 2; a port whose pointers restart at every update swaps with the wrong "
    "partner in later mini-batches.",
    "SwapsMoveEverything": "A swap moves the transition and its priority: the labels and "
    "priorities at every address are checked after each mini-batch.",
    "PhiBelowOne": "phi < 1: only the most recent phi N transitions are ranked.",
    "FrozenRounding": "N f is not an integer (18 * 0.2 = 3.6): F = floor(N f + 0.5) = 4.",
}


def _stream(
    d: Draws, n_batches: int, batch_size: int, td_scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """Uniforms and signed TD errors: normals times a scale that changes over the stream,
    so that the maximum priority rises, falls back and is overwritten."""
    uniforms = d.uniforms(n_batches * batch_size).reshape(n_batches, batch_size)
    scale = td_scale * (1.0 + 2.0 * (np.arange(n_batches) % 37 < 5))
    td = d.normals(n_batches * batch_size).reshape(n_batches, batch_size) * scale[:, None]
    return uniforms, td


def build_stream() -> CaseFile:
    """``replay_stream``: PER and PER + CLA streams, checked after every mini-batch."""
    f = CaseFile(
        unit="stream",
        algorithm="add / segment / sample / update through one replay object",
        paper_ref=["Alg. 1 l. 11", "Alg. 1 l. 12", "Alg. 1 l. 14", "Alg. 1 l. 16", "Alg. 3"],
        description=(
            "Step t adds the transition labelled t (obs = [t]). For per+cla, after the "
            "write to address N - 1 Alg. 2 runs with the next row of segment_td_abs as the "
            "|delta| of the n = max(1, floor(phi N + 0.5)) most recent transitions, oldest "
            "first. From step learn_start on, mini-batch b = t - learn_start uses beta_b = "
            "min(beta_end, beta_start + beta_increment * b), samples K = len(uniforms[b]) "
            "strata from uniforms[b] (as the sampling unit), then updates the sampled "
            "addresses with td_errors[b] (p = |delta| + eps; for per+cla followed by Alg. 3 "
            "as the classification_swap unit, kappa the next write address). Outputs are "
            "recorded after each mini-batch's update."
        ),
        notes=dict(_NOTES),
    )
    # The per-batch priorities and labels (B x N) go to .npy sidecars; every input array
    # (at most B x K elements) stays inline, so a port never needs to read a sidecar.
    f.sidecar_threshold = 1024
    d = Draws(0x5EED000B)
    common = {"alpha": 0.6, "epsilon": 1e-6, "beta_start": 0.4, "beta_end": 1.0}
    g = f.group("replay_stream", common, "PER: sample and update every step")
    u, td = _stream(d, 144, 4, 0.5)
    g.add(
        "N = 16, K = 4, 160 steps, learning from step 16, batch normalisation",
        [
            "Stream",
            "BetaPerBatch",
            "AbsTdPriority",
            "NewItemMaxPriority",
            "WritePosition",
            "BatchNorm",
        ],
        {
            "scheme": "per",
            "capacity": 16,
            "weight_norm": "batch",
            "beta_increment": 3e-3,
            "learn_start": 16,
            "uniforms": u,
            "td_errors": td,
        },
        rtol=1e-12,
    )
    u, td = _stream(d, 117, 5, 1.0)
    g.add(
        "N = 13, K = 5, 130 steps, global normalisation; beta capped from b = 100",
        [
            "Stream",
            "BetaPerBatch",
            "BetaCap",
            "AbsTdPriority",
            "NewItemMaxPriority",
            "WritePosition",
            "GlobalNorm",
            "NonPowerOfTwo",
        ],
        {
            "scheme": "per",
            "capacity": 13,
            "weight_norm": "global",
            "beta_increment": 6e-3,
            "learn_start": 13,
            "uniforms": u,
            "td_errors": td,
        },
        rtol=1e-12,
    )
    g2 = f.group("replay_stream", common, "PER + CLA: Alg. 2 every N writes, Alg. 3 every batch")
    for N, phi, frozen, steps, flags in (
        (20, 1.0, 0.2, 180, []),
        (18, 0.5, 0.2, 144, ["PhiBelowOne", "FrozenRounding"]),
    ):
        n_batches = steps - N
        u, td = _stream(d, n_batches, 4, 1.0)
        n = max(1, int(phi * N + 0.5))
        seg = np.abs(d.normals((steps // N) * n)).reshape(steps // N, n)
        g2.add(
            f"N = {N}, S = 4, K = 4, phi = {phi}, f = {frozen}, {steps} steps: "
            f"{steps // N} segmentations, {n_batches} mini-batches",
            [
                "Stream",
                "Segmentation",
                "PointerPersistence",
                "SwapsMoveEverything",
                "BetaPerBatch",
                "AbsTdPriority",
                "WritePosition",
                "BatchNorm",
                *flags,
            ],
            {
                "scheme": "per+cla",
                "capacity": N,
                "weight_norm": "batch",
                "beta_increment": 2e-3,
                "learn_start": N,
                "uniforms": u,
                "td_errors": td,
                "n_segments": 4,
                "C": 1.0,
                "phi": phi,
                "frozen_fraction": frozen,
                "segment_td_abs": seg,
            },
            rtol=1e-12,
        )
    return f
