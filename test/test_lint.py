"""Linters and typing run as tests."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*args):
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=300)


@pytest.mark.skipif(shutil.which("ruff") is None and _run("ruff", "--version").returncode != 0, reason="ruff not installed")
def test_ruff_clean():
    p = _run("ruff", "check", "dobc_ros", "msg_tools", "test", "bench", "launch", "examples", "docs", "setup.py")
    assert p.returncode == 0, p.stdout + p.stderr


def test_mypy_clean():
    """The package and its tools (the generated ROS 2 message modules are typed as Any: setup.cfg)."""
    p = _run("mypy", "dobc_ros", "msg_tools")
    assert p.returncode == 0, p.stdout + p.stderr


def test_core_never_imports_rclpy():
    mods = ", ".join(f"dobc_ros.core.{f.stem}" for f in (ROOT / "dobc_ros" / "core").glob("*.py") if f.stem != "__init__")
    code = f"import sys, {mods}; print('rclpy' in sys.modules, 'rclpy' in ' '.join(sys.modules))"
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.stdout.split() == ["False", "False"], p.stdout + p.stderr
