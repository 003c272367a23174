import pytest

from binpick.experiments.metrics import summarize, wilson_interval
from binpick.sim.files import append_row, read_rows


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(95, 100)
    assert lo == pytest.approx(0.8882, abs=1e-3) and hi == pytest.approx(0.9785, abs=1e-3)
    assert wilson_interval(0, 0) == (0.0, 0.0)
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(0.7225, abs=1e-3)


def test_summary_counts_failures_by_reason_and_class():
    rows = [
        {"success": True, "outcome": "SUCCESS", "target_class": "screw", "target_type": "screw_M3x12",
         "center_error_px": 1.0, "center_error_mm": 0.6, "wall_s": 1.0, "detect_s": 0.01},
        {"success": False, "outcome": "SLIP", "target_class": "washer", "target_type": "washer_M6",
         "center_error_px": 3.0, "center_error_mm": 1.8, "wall_s": 2.0, "detect_s": 0.03},
    ]
    s = summarize(rows)
    assert s["trials"] == 2 and s["success_rate"] == 0.5
    assert s["failures"] == {"SLIP": 1}
    assert s["success_by_class"]["screw"]["rate"] == 1.0 and s["success_by_class"]["washer"]["rate"] == 0.0
    assert s["center_error_px"]["mean"] == 2.0 and s["center_error_mm"]["median"] == pytest.approx(1.2)
    assert s["seconds_per_trial"] == 1.5


def test_a_torn_row_is_left_out_by_reading_and_cut_off_by_the_next_append(tmp_path):
    path = tmp_path / "rows.jsonl"
    append_row(path, {"trial": 0})
    append_row(path, {"trial": 1})
    with open(path, "a") as f:
        f.write('{"trial": 2')
    before = path.read_bytes()
    assert [r["trial"] for r in read_rows(path)] == [0, 1]
    assert path.read_bytes() == before  # reading never writes
    append_row(path, {"trial": 2})
    assert [r["trial"] for r in read_rows(path)] == [0, 1, 2] and path.read_text().count("\n") == 3


def test_paired_comparison_matches_hand_counts_and_says_inconclusive():
    from binpick.experiments.paired import paired_comparison

    def rows(successes):
        return [{"trial": i, "seed": 100 + i, "success": s} for i, s in enumerate(successes)]

    # 40 trials: both succeed on 30, A alone on 6, B alone on 1, neither on 3.
    a = rows([True] * 30 + [True] * 6 + [False] * 1 + [False] * 3)
    b = rows([True] * 30 + [False] * 6 + [True] * 1 + [False] * 3)
    c = paired_comparison(a, b)
    assert (c["n"], c["a_only"], c["b_only"]) == (40, 6, 1)
    assert c["diff"] == pytest.approx(5 / 40)
    assert c["mcnemar_p"] == pytest.approx(0.125)  # 2 * P(X <= 1), X ~ Binomial(7, 0.5) = 2 * 8/128
    lo, hi = c["ci95"]
    assert lo < c["diff"] < hi and c["verdict"] == ("A better" if lo > 0 else "inconclusive")
    # Where the pairs are uncorrelated (both * neither == a_only * b_only) the interval is Newcombe's hybrid
    # score interval for two independent proportions, from the two Wilson intervals alone.
    ind = paired_comparison(rows([True] * 8 + [True] * 4 + [False] * 4 + [False] * 2),
                            rows([True] * 8 + [False] * 4 + [True] * 4 + [False] * 2))
    (l1, u1), p1 = wilson_interval(12, 18), 12 / 18
    half = ((p1 - l1) ** 2 + (u1 - p1) ** 2) ** 0.5
    assert ind["ci95"] == pytest.approx([-half, half])
    same = paired_comparison(a, a)
    assert same["diff"] == 0 and same["verdict"] == "inconclusive" and same["mcnemar_p"] == 1.0
    wide = paired_comparison(rows([True] * 70 + [False] * 30), rows([False] * 70 + [True] * 30))
    assert wide["verdict"] == "A better" and wide["mcnemar_p"] < 0.05
    # 4 to 0 of 40: Newcombe's interval excludes 0, McNemar's exact p is 2 / 2**4 = 0.125: no side is better.
    four, none = rows([True] * 30 + [True] * 4 + [False] * 6), rows([True] * 30 + [False] * 4 + [False] * 6)
    few = paired_comparison(four, none)
    assert few["ci95"][0] > 0 and few["mcnemar_p"] == pytest.approx(0.125) and few["verdict"] == "inconclusive"
    reversed_ = paired_comparison(none, four)
    assert reversed_["ci95"][1] < 0 and reversed_["verdict"] == "inconclusive"
    with pytest.raises(ValueError, match="share no trial"):
        paired_comparison(a, [{"trial": 0, "seed": 1, "success": True}])


def test_a_p_value_under_a_thousandth_is_not_printed_as_zero():
    from binpick.experiments.paired import p_text

    assert p_text(0.00014) == "< 0.001" and p_text(0.00014, named=True) == "p < 0.001"
    assert p_text(0.0042) == "0.004" and p_text(0.0042, named=True) == "p = 0.004"
    assert p_text(0.001) == "0.001" and p_text(1.0) == "1.000"


def test_atomic_writes_leave_the_old_file_or_the_new_one_and_name_the_path(tmp_path):
    from binpick.sim.files import write_text_atomic

    target = tmp_path / "summary.md"
    write_text_atomic(target, "old\n")
    (tmp_path / "summary.md.tmp").mkdir()  # the temporary name is taken: the write cannot happen
    with pytest.raises(OSError, match="could not write .*summary.md"):
        write_text_atomic(target, "new\n")
    assert target.read_text() == "old\n"
    (tmp_path / "summary.md.tmp").rmdir()
    write_text_atomic(target, "new\n")
    assert target.read_text() == "new\n" and not (tmp_path / "summary.md.tmp").exists()
