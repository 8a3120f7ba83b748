#!/bin/bash
: "${VIRTUAL_ENV:?activate the venv first}"
cd "$(git rev-parse --show-toplevel)"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
for i in 1 2 3 4; do
  for v in head demote; do
    if [ $v = demote ]; then T="--tree $PWD/bench/prototypes/demote_dds_threads"; else T=""; fi
    a=$(head -1 /proc/stat)
    python bench/rt_joiners.py --layout processes --rate 500 --joins 10 --repeats 1 --chrt 20 --no-baseline $T \
      --transport ${TRANSPORT:-default} --domain-id 217 --json bench/results/rt_joiners_demote_dds_threads/${TRANSPORT:-default}_${v}_$i.json > bench/results/rt_joiners_demote_dds_threads/${TRANSPORT:-default}_${v}_$i.txt 2>&1
    b=$(head -1 /proc/stat)
    echo "$v $i steal $(python3 -c "a='$a'.split()[1:];b='$b'.split()[1:];d=[int(y)-int(x) for x,y in zip(a,b)];print(round(100*d[7]/sum(d),2))") $(grep -E '^repeat' bench/results/rt_joiners_demote_dds_threads/${TRANSPORT:-default}_${v}_$i.txt | cut -c1-250)"
  done
done
