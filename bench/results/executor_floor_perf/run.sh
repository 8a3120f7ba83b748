#!/bin/bash
# issue 15: the composed loop's main thread by library (perf cpu-clock), beside the floor, at five rates; one call each,
# in this order, SCHED_FIFO 20 and halt polling 1 ms as goal 1's runs (root). Outputs: rate<R>.txt / .json here.
set -e
cd "$(dirname "$0")/../../.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
out=bench/results/executor_floor_perf
for r in 1000 2000; do
  python bench/executor_floor.py --rate $r --repeats 3 --chrt 20 --haltpoll 1000000 --perf --domain-id 216 --json $out/rate$r.json > $out/rate$r.txt 2>&1
done
for r in 100 250 500; do
  python bench/executor_floor.py --rate $r --repeats 2 --chrt 20 --haltpoll 1000000 --perf --domain-id 216 --json $out/rate$r.json > $out/rate$r.txt 2>&1
done
