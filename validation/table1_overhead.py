r"""Table I: memory, inference counts and sorting cost of PER and PER+CLA, measured.

The paper's Table I, per period (M steps for PER, N steps for PER+CLA):

=========================  =====  ==============
\                          PER    PER+CLA
memory (transitions)       M      N + N_Extra
inference times            M      (1 + φ) N
sorting complexity         M      N and φN
=========================  =====  ==============

This script trains short DDPG runs (default IDP, PER+CLA at N = 669 for φ = 1, ½, ¼ and
PER at M = 10000, ``--periods`` segmentation periods after warm-up and the first fill)
and measures, per period of N (or M) steps:

* memory: Eq. (10) words from ``refcla.replay.memory`` (the paper's accounting) and the bytes
  refcla really allocates (``nbytes``);
* inference times: actor forward passes for acting (counted by wrapping
  ``agent.act``) plus TD-error evaluations for segmentation (``ClassifiedReplay``
  counter ``segmentation_inferences``, Alg. 2 l. 3). The mini-batch TD errors
  of training (K per step) are the same for both schemes and are listed apart;
* sorting: elements sorted (``sorted_elements``, φN per segmentation, Alg. 2 l. 4)
  and listed (``listed_elements``, N per segmentation, Alg. 2 l. 8). PER in refcla
  keeps a sum tree and sorts nothing.

Outputs ``validation/figures/table1_overhead.csv`` and ``table1_overhead.md`` (the table
with the formulas beside the measurements) and prints the table.
"""

from __future__ import annotations

import argparse

from _common import FIGURES, write_csv


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="inverted_double_pendulum")
    ap.add_argument("--capacity", type=int, default=669, help="N of PER+CLA")
    ap.add_argument("--per-capacity", type=int, default=10000, help="M of PER")
    ap.add_argument("--phi", type=float, nargs="+", default=[1.0, 0.5, 0.25])
    ap.add_argument("--periods", type=int, default=3, help="segmentation periods measured")
    ap.add_argument("--warmup", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from refcla.replay import memory
    from refcla.run.train import TrainConfig, Trainer

    N, M = args.capacity, args.per_capacity
    rows = []

    def run(scheme: str, cap: int, phi: float) -> dict:
        # PER+CLA: warm-up and the first fill, then the measured periods. PER counts per
        # step (it has no period event), so it runs as long without filling M.
        fill = max(args.warmup, cap) if scheme == "per+cla" else args.warmup
        steps = fill + args.periods * N
        config = TrainConfig.flat(
            task=args.task,
            scheme=scheme,
            capacity=cap,
            phi=phi,
            steps=steps,
            seed=args.seed,
            warmup=args.warmup,
            eval_every=10 * steps,  # one evaluation, at the end
            eval_episodes=1,
            checkpoint_every=0,
        )
        trainer = Trainer(config)
        agent = trainer.agent
        counts = {"act": 0, "td_rows": 0}
        act, update, evaluate = agent.act, agent.update, trainer.evaluate
        state = {"evaluating": False}

        def counting_act(obs):
            if not state["evaluating"]:
                counts["act"] += 1
            return act(obs)

        def counting_update(batch, weights):
            counts["td_rows"] += len(batch.indices)
            return update(batch, weights)

        def quiet_evaluate():
            state["evaluating"] = True
            try:
                return evaluate()
            finally:
                state["evaluating"] = False

        agent.act = counting_act
        agent.update = counting_update
        trainer.evaluate = quiet_evaluate
        trainer.run(None)
        rep = trainer.replay
        c = rep.counters if hasattr(rep, "counters") else {}
        report = memory.memory_report(args.task, scheme, cap, phi=phi)
        period = cap
        return {
            "steps": steps,
            "counts": counts,
            "cla": c,
            "report": report,
            "period": period,
            "nbytes": rep.nbytes,
        }

    per = run("per", M, 1.0)
    steps = per["steps"]
    p_rep = per["report"]["paper"]
    rows.append(
        dict(
            scheme="per",
            capacity=M,
            phi="",
            period_steps=M,
            memory_transitions_formula=M,
            memory_transitions_eq10=p_rep["table_I"]["memory_transitions"],
            memory_kb_eq10=p_rep["total_kb"],
            allocated_kb=per["nbytes"] / 1000,
            inference_formula=M,
            act_per_period=per["counts"]["act"] / (steps - args.warmup) * M,
            segmentation_inferences_per_period=0.0,
            inference_per_period=per["counts"]["act"] / (steps - args.warmup) * M,
            training_td_per_step=per["counts"]["td_rows"] / max(1, steps - args.warmup),
            sorting_formula="M",
            sorted_per_period=0.0,
            listed_per_period=0.0,
        )
    )
    for phi in args.phi:
        r = run("per+cla", N, phi)
        c = r["cla"]
        seg = c["segmentations"]
        n = max(1, int(phi * N + 0.5))
        trained = r["steps"] - args.warmup
        p = r["report"]["paper"]
        extra = p["extra_words"]["total"] / p["record_words"]
        rows.append(
            dict(
                scheme="per+cla",
                capacity=N,
                phi=phi,
                period_steps=N,
                memory_transitions_formula=f"N + N_Extra = {N} + {extra:.2f}",
                memory_transitions_eq10=p["table_I"]["memory_transitions"],
                memory_kb_eq10=p["total_kb"],
                allocated_kb=r["nbytes"] / 1000,
                inference_formula=f"(1+φ)N = {N + n}",
                act_per_period=r["counts"]["act"] / trained * N,
                segmentation_inferences_per_period=c["segmentation_inferences"] / seg,
                inference_per_period=r["counts"]["act"] / trained * N
                + c["segmentation_inferences"] / seg,
                training_td_per_step=r["counts"]["td_rows"] / max(1, trained),
                sorting_formula=f"N = {N} and φN = {n}",
                sorted_per_period=c["sorted_elements"] / seg,
                listed_per_period=c["listed_elements"] / seg,
                segmentations=seg,
            )
        )
    cols = list(rows[-1])
    write_csv(FIGURES / "table1_overhead.csv", rows, cols)
    md = [
        f"Table I measured: {args.task}, PER at M = {M}, PER+CLA at N = {N}; "
        f"{args.periods} segmentation periods after warm-up ({args.warmup} steps), "
        f"seed {args.seed}.",
        "",
        "| "
        + " | ".join(
            (
                "scheme",
                "φ",
                "memory, formula (transitions)",
                "memory, Eq. (10) (KB)",
                "allocated by refcla (KB)",
                "inferences per period, formula",
                "measured: acting + segmentation",
                "training TD errors per step",
                "sorting, formula",
                "measured: sorted / listed per period",
            )
        )
        + " |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        md.append(
            f"| {r['scheme']} ({'M' if r['scheme'] == 'per' else 'N'} = {r['capacity']}) | "
            f"{r['phi'] if r['phi'] != '' else '—'} | {r['memory_transitions_formula']} | "
            f"{r['memory_kb_eq10']:.1f} | {r['allocated_kb']:.1f} | {r['inference_formula']} | "
            f"{r['act_per_period']:.0f} + {r['segmentation_inferences_per_period']:.0f} = "
            f"{r['inference_per_period']:.0f} | {r['training_td_per_step']:.0f} | "
            f"{r['sorting_formula']} | "
            f"{r['sorted_per_period']:.0f} / {r['listed_per_period']:.0f} |"
        )
    md.append("")
    md.append(
        "Periods: M steps for PER, N steps for PER+CLA (Table I). PER in refcla sorts nothing "
        "(a sum tree, O(log M) per priority update)."
    )
    text = "\n".join(md) + "\n"
    (FIGURES / "table1_overhead.md").write_text(text)
    print(text)
    print("wrote table1_overhead.csv and table1_overhead.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
