#!/usr/bin/env bash
# Every setting tried (docs/BEYOND_THE_PAPER.md, section 6); each line writes <case>.csv/.json/.png beside this file.
# h = 0.05 s input hold; N = horizon in intervals (H = N h); r = intervals applied per solve (replanning r h).
set -euo pipefail
cd "$(dirname "$0")"
PY="nice -n 19 python run.py"
for model in nominal true; do
  $PY --band printed --model $model --horizon 20     # H = 1 s
  $PY --band printed --model $model --horizon 40     # H = 2 s (the windowed bounds' window)
  $PY --band printed --model $model --horizon 60     # H = 3 s
  $PY --band working --model $model --horizon 20     # H = 1 s
done
$PY --band printed --model true --horizon 80       # H = 4 s
$PY --band printed --model nominal --horizon 80    # H = 4 s
$PY --band printed --model held --horizon 80       # diagnostic: exact dF + d at x(t_k), held over H = 4 s
$PY --band printed --model true --horizon 100      # H = 5 s
# tried and stopped by hand at t ~ 8 s (2-10 s per solve): printed_true_N40_r1_minimax.partial.txt
# $PY --band printed --model true --horizon 40 --objective minimax
$PY --band working --model nominal --horizon 40              # H = 2 s
$PY --band working --model nominal --horizon 20 --replan 2   # replanning every 0.1 s
python run.py --table   # -> metrics.md
