"""Fuzzy logic system, eqs. (5)-(6)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dobc_ros.core.fuzzy import FuzzySystem

PAPER_CENTRES = np.array([-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5])


@pytest.mark.parametrize("layout", ["diagonal", "grid"])
@pytest.mark.parametrize("scale", [0.0, 0.1, 1.0, 10.0, 1e3, 1e8])
def test_basis_is_a_partition_of_unity(layout, scale, rng):
    fs = FuzzySystem(3, PAPER_CENTRES, [2.0], layout)
    for _ in range(20):
        phi = fs.basis(scale * rng.standard_normal(3))
        assert np.all(np.isfinite(phi))
        assert np.all(phi >= 0)
        assert_allclose(phi.sum(), 1.0, rtol=0, atol=1e-12)


def test_basis_survives_total_underflow():
    fs = FuzzySystem(4, PAPER_CENTRES, [0.01])
    z = np.full(4, 1e6)
    assert np.all(fs.memberships(z) == 0.0)  # every membership underflows...
    phi = fs.basis(z)  # ...yet no 0/0
    assert np.all(np.isfinite(phi))
    assert_allclose(phi.sum(), 1.0, atol=1e-12)
    assert phi.argmax() == len(PAPER_CENTRES) - 1  # the nearest set wins


def test_paper_memberships_and_diagonal_rules(rng):
    """Section 6: mu_j(z) = exp(-0.5 (z - c_j)^2 / 4); rule j = set j on every input."""
    fs = FuzzySystem(4, PAPER_CENTRES, [2.0], "diagonal")
    z = rng.uniform(-2, 2, 4)
    mu = np.exp(-0.5 * (z[None, :] - PAPER_CENTRES[:, None]) ** 2 / 4.0)
    assert_allclose(fs.memberships(z), mu, rtol=1e-14)
    act = mu.prod(axis=1)
    assert_allclose(fs.basis(z), act / act.sum(), rtol=1e-12)
    assert fs.n_rules == 7


def test_grid_layout_enumerates_all_combinations(rng):
    c = np.array([-1.0, 0.0, 1.0])
    fs = FuzzySystem(2, c, [1.0, 0.5, 2.0], "grid")
    assert fs.n_rules == 9
    z = rng.standard_normal(2)
    mu = fs.memberships(z)  # (3 sets, 2 inputs)
    act = np.array([mu[i, 0] * mu[j, 1] for i in range(3) for j in range(3)])
    assert_allclose(fs.basis(z), act / act.sum(), rtol=1e-12)


def test_output_is_w_transpose_phi(rng):
    fs = FuzzySystem(4, PAPER_CENTRES, [2.0])
    W = rng.standard_normal((7, 2))
    z = rng.standard_normal(4)
    assert_allclose(fs.output(W, z), W.T @ fs.basis(z), rtol=1e-14)


@pytest.mark.parametrize("kw", [dict(widths=[0.0]), dict(widths=[1.0, 2.0]), dict(layout="full")])
def test_bad_definitions_are_refused(kw):
    args = dict(n_inputs=2, centres=PAPER_CENTRES, widths=[1.0], layout="diagonal") | kw
    with pytest.raises(ValueError):
        FuzzySystem(**args)
