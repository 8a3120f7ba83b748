"""Imports go one way: ``msg_tools`` may use ``dobc_ros``, never the reverse; ``dobc_ros.core`` never loads rclpy.

Each check runs in a fresh interpreter, so nothing imported by the test session can hide a wrong import.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: imports every module of a package (pkgutil walk); a module whose optional extra is missing is reported, not fatal
WALK = """
import importlib, json, pkgutil, sys
pkg = importlib.import_module(sys.argv[1])
done, missing = [], {}
for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
    try:
        importlib.import_module(info.name)
        done.append(info.name)
    except ModuleNotFoundError as exc:  # an optional extra (numba, mujoco, pinocchio, ...) not installed
        if exc.name and exc.name.split(".")[0] in ("dobc_ros", "msg_tools"):
            raise
        missing[info.name] = exc.name
print(json.dumps({"imported": done, "missing": missing, "modules": sorted(sys.modules)}))
"""


def _walk(package: str) -> dict:
    p = subprocess.run([sys.executable, "-c", WALK, package], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_importing_every_dobc_ros_module_leaves_msg_tools_out():
    got = _walk("dobc_ros")
    assert "dobc_ros.sync" in got["imported"] and "dobc_ros.nodes.plant_simulator" in got["imported"]
    assert len(got["imported"]) >= 30, got  # the walk did reach the package's modules
    leaked = [m for m in got["modules"] if m == "msg_tools" or m.startswith("msg_tools.")]
    assert leaked == [], leaked


def test_core_and_sync_never_load_rclpy():
    got = _walk("dobc_ros.core")
    assert "dobc_ros.core.labels" in got["imported"]
    code = "import sys, dobc_ros.sync, dobc_ros.messages; print(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'))"
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and p.stdout.strip() == "[]", p.stdout + p.stderr
    assert [m for m in got["modules"] if m.split(".")[0] == "rclpy"] == []
