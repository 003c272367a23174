"""Paired comparison of two proposers on the same trial seeds: the difference of their success rates with
Newcombe's interval for paired proportions (method 10, from the two Wilson intervals) and McNemar's exact
test on the discordant trials (docs/DESIGN.md).  A side is better only where both say so: the interval excludes 0
and McNemar's p is under ALPHA.  With few discordant trials the two disagree (4 to 0 of 40: the interval excludes
0, p = 0.125), and then the verdict is "inconclusive"."""

from __future__ import annotations

import math

from scipy.stats import binomtest

from binpick.experiments.metrics import wilson_interval
from binpick.sim.errors import ConfigError

ALPHA = 0.05  # McNemar's two-sided level, the interval's 95%


def p_text(p: float, named: bool = False) -> str:
    """A p-value for a table, to three decimals and "< 0.001" below them (not "0.000"); named: "p = 0.012",
    "p < 0.001"."""
    if p < 0.001:
        return "p < 0.001" if named else "< 0.001"
    return f"p = {p:.3f}" if named else f"{p:.3f}"


def paired_comparison(rows_a: list[dict], rows_b: list[dict]) -> dict:
    """A against B over the trials both ran (matched by trial index and seed).

    Returns n, the success rates, diff = rate_a - rate_b with its 95% interval, the discordant counts
    (a_only: A succeeded where B failed; b_only), McNemar's exact p-value and a verdict (the module's rule)."""
    b_by = {(r["trial"], r["seed"]): r["success"] for r in rows_b}
    pairs = [(r["success"], b_by[(r["trial"], r["seed"])]) for r in rows_a if (r["trial"], r["seed"]) in b_by]
    n = len(pairs)
    if n == 0:
        raise ConfigError("the two runs share no trial (index and seed): a paired comparison needs the same seeds")
    both = sum(a and b for a, b in pairs)
    a_only = sum(a and not b for a, b in pairs)
    b_only = sum(b and not a for a, b in pairs)
    neither = n - both - a_only - b_only
    p1, p2 = (both + a_only) / n, (both + b_only) / n
    l1, u1 = wilson_interval(both + a_only, n)
    l2, u2 = wilson_interval(both + b_only, n)
    denom = math.sqrt((both + a_only) * (b_only + neither) * (both + b_only) * (a_only + neither))
    phi = (both * neither - a_only * b_only) / denom if denom else 0.0
    d = p1 - p2
    lo = d - math.sqrt(max(0.0, (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2))
    hi = d + math.sqrt(max(0.0, (u1 - p1) ** 2 - 2 * phi * (u1 - p1) * (p2 - l2) + (p2 - l2) ** 2))
    discordant = a_only + b_only
    p = binomtest(a_only, discordant, 0.5).pvalue if discordant else 1.0
    decided = p < ALPHA
    verdict = "A better" if lo > 0 and decided else "B better" if hi < 0 and decided else "inconclusive"
    return {"n": n, "rate_a": p1, "rate_b": p2, "diff": d, "ci95": [max(-1.0, lo), min(1.0, hi)],
            "a_only": a_only, "b_only": b_only, "mcnemar_p": float(p), "verdict": verdict}
