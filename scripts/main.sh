#!/usr/bin/env bash
# The main job: install into ./.venv, run the four-node suite (lockstep) on the default scenario,
# record a rosbag2 (MCAP) bag, and write the paper's Figures 1-6 plus metrics from the bag.
#   bash scripts/main.sh [DURATION_S]      outputs: out/bag/, out/run.csv, out/figures/
set -euo pipefail
cd "$(dirname "$0")/.."
DURATION="${1:-25}"
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/pip install --quiet '.[ros,bag]'   # any pip builds a wheel (pyproject.toml): the scripts are in .venv/bin
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
rm -rf out/bag out/figures && mkdir -p out
.venv/bin/dobc-launch --config config/paper_sec5_working.yaml --mode lockstep --duration "$DURATION" \
    --record out/bag --csv out/run.csv --plots out/figures --log-dir out/logs
