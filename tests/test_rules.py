"""Table 7-1: the seed's kept cell, the designed properties, and the numpy inference against
scikit-fuzzy's control API (the golden reference)."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from fnn.fuzzy_infer import FuzzyAdjuster, skfuzzy_compute
from fnn.memberships import memberships
from fnn.rules import DEFAULT_TABLE, RuleTableError, load_rule_table, rule_table_from_dict

TABLE = load_rule_table()
LEVEL = TABLE.out_index  # [j (e_dot), i (e)], 0 = VVS ... 6 = VVB
SIGNED = np.arange(-3, 4)  # term index -3 (BN) .. +3 (BP)


def test_that_the_seeds_cell_holds():
    # "if the error is BN and the error rate is BP then the adjustment should be M"
    assert TABLE.lookup("BN", "BP") == "M"
    # "second column and last row": column 1 of the matrix (after the label column), last row
    assert TABLE.terms_out[LEVEL[-1, 0]] == "M"


def test_that_the_table_is_symmetric_in_sign():
    np.testing.assert_array_equal(LEVEL, LEVEL[::-1, ::-1])


def test_that_adjustment_grows_with_error_size_while_the_error_grows():
    # growing error: e and e_dot of the same sign; for each e_dot > 0, along e = ZO..BP
    for j in range(4, 7):
        row = LEVEL[j, 3:]
        assert np.all(np.diff(row) >= 0), (TABLE.terms_in[j], row)
        assert row[-1] > row[0]


def test_that_growing_error_gets_more_than_shrinking_error():
    for i, s in enumerate(SIGNED):
        if s == 0:
            continue
        # e_dot moving from against e's sign to along it
        col = LEVEL[:, i] if s > 0 else LEVEL[::-1, i]
        assert np.all(np.diff(col) >= 0), (TABLE.terms_in[i], col)
        assert col[-1] > col[0]


def test_that_rest_is_smallest_and_big_growing_error_is_largest():
    assert TABLE.lookup("ZO", "ZO") == "VVS"
    assert TABLE.lookup("BP", "BP") == "VVB" and TABLE.lookup("BN", "BN") == "VVB"
    assert LEVEL.min() == 0 and LEVEL.max() == 6
    # leaving zero in either direction needs more than staying there
    assert LEVEL[0, 3] > LEVEL[3, 3] and LEVEL[6, 3] > LEVEL[3, 3]


def test_that_a_table_contradicting_the_seed_is_refused(tmp_path):
    data = yaml.safe_load(DEFAULT_TABLE.read_text())
    data["table"]["BP"][0] = "VVB"
    with pytest.raises(RuleTableError, match="seed says M"):
        rule_table_from_dict(data, "x.yaml")


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["table"].pop("ZO"), "missing row 'ZO'"),
        (lambda d: d["table"]["SN"].append("M"), "must list 7"),
        (lambda d: d["table"]["SN"].__setitem__(2, "HUGE"), "unknown output term 'HUGE'"),
        (lambda d: d.__setitem__("e_universe", [1, -1]), "e_universe: needs hi > lo"),
    ],
)
def test_that_malformed_tables_are_refused_naming_the_problem(edit, message):
    data = yaml.safe_load(DEFAULT_TABLE.read_text())
    edit(data)
    with pytest.raises(RuleTableError, match=message):
        rule_table_from_dict(data, "x.yaml")


def test_that_a_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(RuleTableError, match="not found"):
        load_rule_table(tmp_path / "nope.yaml")


# ---- inference ------------------------------------------------------------------------------
ADJ = FuzzyAdjuster.from_table(TABLE)


GOLDEN = Path(__file__).parent / "data" / "skfuzzy_table_7_1.npz"


def test_that_numpy_mamdani_matches_skfuzzy_control_on_the_golden_grid():
    # 25 x 25 grid computed with skfuzzy.control by `python -m fnn.fuzzy_infer <file>`
    with np.load(GOLDEN) as g:
        np.testing.assert_array_equal(g["out_index"], TABLE.out_index,
                                      err_msg="golden file is stale: rerun fnn.fuzzy_infer")
        got = ADJ.mamdani(g["e"], g["e_dot"], n_points=int(g["n_points"]))
        ref = g["adjustment"]
    # measured: max 6.0e-3 (skfuzzy inserts the points where each set crosses its cut and
    # interpolates the sampled input sets); most points agree far closer
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-2)
    assert np.median(np.abs(got - ref)) < 1e-3


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_that_numpy_mamdani_matches_skfuzzy_control_computed_here():
    sim = ADJ.skfuzzy_simulation(n_points=201)
    rng = np.random.default_rng(11)
    e, d = rng.uniform(-1.1, 1.1, 20), rng.uniform(-3.3, 3.3, 20)
    ref = np.array([skfuzzy_compute(sim, a, b) for a, b in zip(e, d, strict=True)])
    np.testing.assert_allclose(ADJ.mamdani(e, d), ref, rtol=0, atol=1e-2)


def test_that_sugeno_is_the_weighted_average_of_the_rule_singletons():
    rng = np.random.default_rng(7)
    e, d = rng.uniform(-1, 1, 50), rng.uniform(-3, 3, 50)
    got = ADJ.sugeno(e, d)
    centres = np.asarray(ADJ.out_terms.centres)
    for k in range(50):  # an explicit rule-by-rule loop
        num = den = 0.0
        mu_e = memberships(ADJ.e_terms, e[k])
        mu_d = memberships(ADJ.e_dot_terms, d[k])
        for a, b, c in TABLE.rules():
            w = mu_e[TABLE.terms_in.index(a)] * mu_d[TABLE.terms_in.index(b)]
            num += w * centres[TABLE.terms_out.index(c)]
            den += w
        assert got[k] == pytest.approx(num / den, abs=1e-12)


def test_that_both_inferences_give_the_seed_cell_at_its_corner_and_clip_outside():
    # at (e, e_dot) = (BN, BP) only that rule fires fully: the adjustment is near M's centre
    m = float(ADJ.mamdani(-1.0, 3.0))
    assert abs(m - ADJ.out_terms.centres[3]) < 0.05
    assert float(ADJ.sugeno(-1.0, 3.0)) == pytest.approx(ADJ.out_terms.centres[3], abs=0.02)
    assert ADJ.mamdani(-5.0, 9.0) == pytest.approx(m, abs=1e-12)
    assert ADJ.sugeno(np.zeros((2, 3)), 0.0).shape == (2, 3)


def test_that_the_vectorised_centroid_is_skfuzzys_centroid():
    import skfuzzy as fuzz

    from fnn.fuzzy_infer import _centroid_weights

    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 1, 57))  # uneven spacing too
    w_area, w_moment = _centroid_weights(x)
    for _ in range(5):
        mf = np.clip(rng.normal(0.3, 0.4, len(x)), 0, 1)
        assert (mf @ w_moment) / (mf @ w_area) == pytest.approx(fuzz.centroid(x, mf), abs=1e-12)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_that_a_table_not_using_every_output_term_still_matches_skfuzzy():
    data = yaml.safe_load(DEFAULT_TABLE.read_text())
    for row in data["table"].values():
        row[:] = ["VB" if cell == "VVB" else cell for cell in row]
    adj = FuzzyAdjuster.from_table(rule_table_from_dict(data, "x.yaml"))
    sim = adj.skfuzzy_simulation()
    for e, d in ((-0.9, -2.5), (0.8, 2.9), (0.1, 0.3)):
        assert float(adj.mamdani(e, d)) == pytest.approx(skfuzzy_compute(sim, e, d), abs=1e-2)
