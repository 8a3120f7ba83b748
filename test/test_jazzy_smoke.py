"""Smoke test that CI also runs on the Jazzy (LTS) wheels: the four nodes in lockstep reproduce dobc-sim.

The rclpy distribution and version in use are printed in pytest's header (test/conftest.py).
"""

import numpy as np
from numpy.testing import assert_allclose
from test_nodes_live import PAPER, run_lockstep

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.simulate import simulate


def test_lockstep_smoke(tmp_path):
    cols, data, _ = run_lockstep(tmp_path, PAPER, 0.3)
    values, _ = validate(load_params_file(PAPER))
    sim = simulate(values, "sampled", 0.3)
    assert data.shape == sim.data.shape
    assert_allclose(data, sim.data, rtol=0, atol=1e-9)
    assert np.all(np.isfinite(data))
