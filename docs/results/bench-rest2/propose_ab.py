"""Whole propose() beside its network (experiments/proposer_bench.py), the commit before and this tree,
alternating, each in its own process
(experiments/before_after.py says how to set up the commit before):

    python docs/results/bench-rest2/propose_ab.py OUT_DIR [ROUNDS]

writes OUT_DIR/propose.json (every run's rows) and propose.md (the table)."""

import sys

from binpick.experiments import before_after

SHIPPED = (("yolov8-n", "bin-dense-v0"), ("yolov8-p2-n", "bin-dense-v0"), ("soe-yolov8-n", "bin-dense-v0"),
           ("csam-yolo", "bits-v0"))
CODE = ("import json; from binpick.experiments.proposer_bench import bench_proposers; "
        f"print(json.dumps(bench_proposers(shipped={SHIPPED!r})))")


def table(runs: dict, rounds: int) -> str:
    def cells(which: str, i: int, value) -> str:
        return " / ".join(value(runs[f"{which}{r}"][i]) for r in range(1, rounds + 1))

    lines = ["| proposer | frames of | network ms, before | propose() ms, before | network ms, after | "
             "propose() ms, after | propose() - network, before ; after | propose() / network, before ; after |",
             "|" + "---|" * 8]
    for i, row in enumerate(runs["before1"]):
        net, whole = (lambda x: f"{x['network_ms']:.0f}"), (lambda x: f"{x['propose_ms']:.0f}")
        rest, ratio = (lambda x: f"{x['propose_ms'] - x['network_ms']:.0f}"), (lambda x: f"{x['ratio']:.2f}")
        lines.append(f"| {row['proposer']} | {row['scene']} | {cells('before', i, net)} | {cells('before', i, whole)} "
                     f"| {cells('after', i, net)} | {cells('after', i, whole)} | {cells('before', i, rest)} ; "
                     f"{cells('after', i, rest)} | {cells('before', i, ratio)} ; {cells('after', i, ratio)} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    before_after.main(CODE, "propose", table, lambda rows: [(x["proposer"], round(x["network_ms"]),
                                                            round(x["propose_ms"])) for x in rows], sys.argv)
