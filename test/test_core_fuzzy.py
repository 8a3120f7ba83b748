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


@pytest.mark.parametrize("layout", ["diagonal", "grid"])
def test_output_is_a_convex_combination_of_the_weights_linear_in_w(layout, rng):
    """eq. (5) with phi a partition of unity: every output lies between the smallest and largest weight of its column,
    equal rows give that row whatever z is, and the output is linear in W."""
    fs = FuzzySystem(2, np.array([-1.0, 0.0, 1.0]), [0.7], layout)
    r = fs.n_rules
    for _ in range(20):
        z = 2 * rng.standard_normal(2)
        W1, W2 = rng.standard_normal((r, 3)), rng.standard_normal((r, 3))
        y = fs.output(W1, z)
        assert y.shape == (3,)
        assert np.all(W1.min(axis=0) - 1e-12 <= y) and np.all(y <= W1.max(axis=0) + 1e-12)
        row = rng.standard_normal(3)
        assert_allclose(fs.output(np.tile(row, (r, 1)), z), row, rtol=1e-12)
        assert_allclose(fs.output(2.0 * W1 - 3.0 * W2, z), 2.0 * y - 3.0 * fs.output(W2, z), rtol=1e-10, atol=1e-12)
    # one rule's weight 1 and the rest 0 give that rule's phi, which is largest for the rule centred at z
    e = np.zeros((r, 1))
    e[r // 2] = 1.0
    phi = fs.basis(np.zeros(2))
    assert_allclose(fs.output(e, np.zeros(2)), [phi[r // 2]], rtol=1e-15)
    assert phi.argmax() == r // 2


@pytest.mark.parametrize("kw", [dict(widths=[0.0]), dict(widths=[1.0, 2.0]), dict(layout="full")])
def test_bad_definitions_are_refused(kw):
    args = dict(n_inputs=2, centres=PAPER_CENTRES, widths=[1.0], layout="diagonal") | kw
    with pytest.raises(ValueError):
        FuzzySystem(**args)
