"""Memberships of figure 7-11: the numpy run-time path against scikit-fuzzy's generators."""

import numpy as np
import pytest
import skfuzzy as fuzz

from fnn.memberships import (
    INPUT_TERMS,
    OUTPUT_TERMS,
    MembershipError,
    adjustment_terms,
    error_rate_terms,
    error_terms,
    memberships,
    seven_terms,
    skfuzzy_memberships,
)

ALL_SETS = [error_terms(), error_rate_terms(), adjustment_terms()]


@pytest.mark.parametrize("terms", ALL_SETS, ids=lambda t: t.name)
def test_that_numpy_memberships_equal_skfuzzy_on_a_grid(terms):
    # the universe and half a span beyond each edge
    x = np.linspace(terms.lo - 0.5 * terms.span, terms.hi + 0.5 * terms.span, 1001)
    np.testing.assert_allclose(memberships(terms, x), skfuzzy_memberships(terms, x),
                               rtol=0, atol=1e-12)


def test_that_inner_terms_are_skfuzzy_gaussians_and_ends_are_shoulders():
    t = error_rate_terms()
    x = np.linspace(-3, 3, 601)
    mu = memberships(t, x)
    # an independent construction: skfuzzy.gaussmf with sigma from the 0.5 crossover at h/2
    h = 1.0
    sigma = (h / 2) / np.sqrt(2 * np.log(2))
    np.testing.assert_allclose(mu[:, 3], fuzz.gaussmf(x, 0.0, sigma), atol=1e-12)
    np.testing.assert_allclose(mu[:, 0], np.clip((-2.0 - x) / 1.0, 0, 1), atol=1e-12)
    np.testing.assert_allclose(mu[:, 6], fuzz.trimf(x, [2.0, 3.0, 4.0]), atol=1e-12)


@pytest.mark.parametrize("terms", ALL_SETS, ids=lambda t: t.name)
def test_that_each_term_peaks_at_its_centre_and_neighbours_cross_at_one_half(terms):
    c = np.asarray(terms.centres)
    np.testing.assert_allclose(c, np.linspace(terms.lo, terms.hi, 7), atol=1e-12)
    mu_c = memberships(terms, c)
    np.testing.assert_allclose(np.diag(mu_c), 1.0, atol=1e-12)
    mid = 0.5 * (c[:-1] + c[1:])
    mu_m = memberships(terms, mid)
    for k in range(6):
        assert mu_m[k, k] == pytest.approx(0.5, abs=1e-12)
        assert mu_m[k, k + 1] == pytest.approx(0.5, abs=1e-12)


def test_that_memberships_keep_the_input_shape_and_term_names():
    t = error_terms()
    assert t.names == INPUT_TERMS and adjustment_terms().names == OUTPUT_TERMS
    assert memberships(t, np.zeros((3, 4))).shape == (3, 4, 7)
    assert memberships(t, 0.2).shape == (7,)
    assert t.index("ZO") == 3


def test_that_bad_term_sets_are_refused():
    with pytest.raises(MembershipError, match="hi > lo"):
        seven_terms("x", 1.0, -1.0)
    with pytest.raises(MembershipError, match="seven"):
        seven_terms("x", -1.0, 1.0, names=("A", "B"))
    with pytest.raises(MembershipError, match="no term"):
        error_terms().index("HUGE")
