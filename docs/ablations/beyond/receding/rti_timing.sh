#!/usr/bin/env bash
# What one plan costs, measured from outside the process (docs/BEYOND_THE_PAPER.md §6.6): the CPU time (user + sys,
# GNU time) of a whole run.py process at two durations, the difference divided by the difference in plans, so that
# start-up, the first plan (IPOPT in both), the CSV and the figure cancel. Working band, model nominal, H = 1 s,
# replanning every 0.05 s; RTI at 5 s and 25 s (100 and 500 plans), IPOPT at 1 s and 3 s (20 and 60 plans: a 25 s
# IPOPT run takes minutes). Three repeats, the four kinds interleaved, one process at a time.
# Usage: bash rti_timing.sh > rti_timing.txt   (outputs of the runs go to a temporary folder)
set -euo pipefail
cd "$(dirname "$0")"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
{
echo "# kind duration_s plans user_s sys_s wall_s   ($(date -u +%FT%TZ), $(nproc) CPUs, load average before: $(cut -d' ' -f1-3 /proc/loadavg))"
for rep in 1 2 3; do
  for kind in "rti 5" "ipopt 1" "rti 25" "ipopt 3"; do
    set -- $kind
    extra=""; [ "$1" = rti ] && extra="--solver rti"
    /usr/bin/time -f "%U %S %e" -o "$tmp/time" python run.py --band working --model nominal --horizon 20 \
      --duration "$2" $extra --output-dir "$tmp" > /dev/null
    plans=$(python -c "print(round($2 / 0.05))")
    echo "$1 $2 $plans $(cat "$tmp/time")"
  done
done
echo "# load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
} > "$tmp/rows"
cat "$tmp/rows"
# per plan = (CPU of the long run - CPU of the short run) / (plans of the long - plans of the short), per repeat
awk '!/^#/ { cpu = $4 + $5; if ($2 == 5 || $2 == 1) { short[$1] = cpu; sp[$1] = $3 } else {
  printf "repeat: %s %.2f ms CPU per plan (incl. the 50 simulated plant steps and observer updates between plans)\n", $1, 1000 * (cpu - short[$1]) / ($3 - sp[$1]) } }' "$tmp/rows"
