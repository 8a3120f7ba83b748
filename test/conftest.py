"""Shared fixtures and small test plants."""

from __future__ import annotations

import numpy as np
import pytest

from dobc_ros.core.plants import Plant


class ConstantGainPlant(Plant):
    """Well-posed test plant of any order: F(x) = -a x_n - b x_1, constant invertible G, optional constant d."""

    name = "test_constant_gain"

    def __init__(self, n: int = 2, m: int = 2, d_const=None, **kw):
        super().__init__(**kw)
        self.n, self.m = n, m
        rng = np.random.default_rng(7)
        self._G = np.eye(m) * 1.5 + 0.3 * rng.standard_normal((m, m))
        self._d = np.zeros(m) if d_const is None else np.asarray(d_const, dtype=float)

    def F(self, x):
        return -0.5 * x[-self.m:] - np.sin(x[:self.m])

    def G(self, x):
        return self._G

    def d(self, x, t):
        return self._d


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
