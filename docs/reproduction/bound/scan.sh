#!/usr/bin/env bash
# Band-scale scan of the omniscient minimax bound (docs/REPRODUCTION.md, "The physical limit").
# Plant (52), reference, x(0) of config/paper_sec5.yaml; T = 25 s, T0 = 5 s. Coarse and quick: h = 0.1 s,
# one start (the clipped exact-tracking input), no h/2 check, no windows. The scales that bracket the
# thresholds are re-run with the full checks (commands in REPRODUCTION.md).
# Usage: bash docs/reproduction/bound/scan.sh [kind ...]   (kinds: both u1 u2 refine partners; default both u1 u2)
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=docs/reproduction/bound/scan
mkdir -p "$OUT"
run() {  # kind, scale arguments...
  local kind=$1; shift
  local tag="${kind}_$(echo "$*" | tr ' ' '_')"
  dobc-bound --config config/paper_sec5.yaml --objective minimax --duration 25 --transient 5 \
    --band-scale "$@" --interval 0.1 --starts 1 --no-halving --window 0 --quiet --json "$OUT/$tag.json"
  python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(sys.argv[2], *sys.argv[3:], d['solver_status'], 'max|e| =', [round(v, 5) for v in d['max_abs_error']], 'sat =', [round(v, 3) for v in d['saturated_fraction']])" "$OUT/$tag.json" "$kind" "$@"
}
kinds=("${@:-both u1 u2}")
for kind in ${kinds[@]}; do
  case $kind in
    both) for s in 0.8 0.9 1.25 1.6 2 3 5 8 12; do run both "$s"; done ;;
    u1) for s in 1.25 2 3 5 8 12 20; do run u1 "$s" 1; done ;;
    u2) for s in 1.25 1.6 2 3 5; do run u2 1 "$s"; done ;;
    # second pass: bracket the thresholds more finely
    refine) for s in 0.95 1 3.5 4 4.5; do run both "$s"; done
            for s in 0.8 0.9 0.95; do run u1 "$s" 1; done
            for s in 0.8 0.9 0.95; do run u2 1 "$s"; done ;;
    # each input scaled with the other at the working configuration's scale (u1 x15, u2 x2.5)
    partners) for s in 1 2 3 5 8; do run u1_at_u2x2.5 "$s" 2.5; done
              for s in 1 1.25 1.6 2; do run u2_at_u1x15 15 "$s"; done ;;
  esac
done
