#!/bin/bash
# issue 15, 2026-12-22: five per-message savings (hot_path_diet.patch, against 888d822) measured from outside with
# executor_floor in both orders, then in-process with the callback probe. Root (SCHED_FIFO, halt polling).
set -e
cd "$(dirname "$0")/../../.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
out=bench/results/executor_floor_diet_ab
rm -rf /tmp/tree_head /tmp/tree_new && mkdir -p /tmp/tree_head /tmp/tree_new
git archive 888d822 dobc_ros msg_tools | tar -x -C /tmp/tree_head
git archive 888d822 dobc_ros msg_tools | tar -x -C /tmp/tree_new && (cd /tmp/tree_new && git apply --include='dobc_ros/*' "$OLDPWD/$out/hot_path_diet.patch")
git apply $out/hot_path_diet.patch   # the diet as the working tree, 888d822 as --tree
python bench/executor_floor.py --rate 1000 --repeats 4 --chrt 20 --haltpoll 1000000 --tree /tmp/tree_head --domain-id 211 --json $out/set1_new_vs_headtree.json > $out/set1_new_vs_headtree.txt 2>&1
git apply -R $out/hot_path_diet.patch  # and the other way round
python bench/executor_floor.py --rate 1000 --repeats 4 --chrt 20 --haltpoll 1000000 --tree /tmp/tree_new --domain-id 212 --json $out/set2_head_vs_newtree.json > $out/set2_head_vs_newtree.txt 2>&1
# the same two with --perf (3 repeats each): set3_new_vs_headtree_perf.*, set4_head_vs_newtree_perf.*
# in-process: mkdir -p /tmp/cbt2 && cp bench/prototypes/callback_time_sitecustomize.py /tmp/cbt2/sitecustomize.py, then twice
# for each tree: DOBC_CBT=/tmp/cbt2/out DOBC_CBT_FUNCS="dobc_ros.nodes.common:DobcNode:now dobc_ros.nodes.common:DobcNode:receive"
#   PYTHONPATH=/tmp/cbt2:<tree> dobc-launch --mode realtime --composed --duration 8 --quiet --config config/paper_sec5_working.yaml
# (callback_probe.txt)
