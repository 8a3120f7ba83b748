#!/usr/bin/env bash
# The main job: install into ./.venv, run the four-node suite (lockstep) on the default scenario,
# record a rosbag2 (MCAP) bag, and write the paper's Figures 1-6 plus metrics from the bag.
#   bash scripts/main.sh [DURATION_S]      outputs: out/bag/, out/run.csv, out/figures/
set -euo pipefail
cd "$(dirname "$0")/.."
DURATION="${1:-25}"
[ -x .venv/bin/python ] || python3 -m venv .venv
# pip older than 23.1 (Debian's python3.11 venv has 23.0.1) installed this project without a wheel before it had a
# pyproject.toml, honouring setup.cfg's install_scripts (the colcon layout: .venv/lib/dobc_ros/), so dobc-launch was
# not in .venv/bin; pyproject.toml fixes that for every pip, the upgrade and --use-pep517 say it here as well
.venv/bin/pip install --quiet --upgrade pip || true
.venv/bin/pip install --quiet --use-pep517 '.[ros,bag]'
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
rm -rf out/bag out/figures && mkdir -p out
.venv/bin/dobc-launch --config config/paper_sec5_working.yaml --mode lockstep --duration "$DURATION" \
    --record out/bag --csv out/run.csv --plots out/figures --log-dir out/logs
