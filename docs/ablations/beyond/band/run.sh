#!/usr/bin/env bash
# The narrowest band on which the scheme keeps max |e| <= 0.05 after 5 s (docs/BEYOND_THE_PAPER.md §4):
# the paper's scheme (paper_sec5_working.yaml) and the no-double-counting variant (paper_sec5_beyond.yaml)
# on bands (u1 x S1, u2 x S2) of the printed band [-2, 1.8] x [-1.5, 1.2], 25 s sampled, transient 5 s.
#   bash docs/ablations/beyond/band/run.sh [u1] [u2] [both]   # (default all) writes docs/ablations/beyond/band/{u1,u2,both}/metrics.md
set -euo pipefail
cd "$(dirname "$0")/../../../.."
O=docs/ablations/beyond/band
band() {  # S1 S2 -> @saturation_lower=[..]@saturation_upper=[..]
  python3 -c "import sys; s1, s2 = map(float, sys.argv[1:]); print(f'@saturation_lower=[{-2.0*s1!r}, {-1.5*s2!r}]@saturation_upper=[{1.8*s1!r}, {1.2*s2!r}]')" "$1" "$2"
}
specs() {  # list of "S1 S2" -> specs for both configs
  local out=()
  for p in "$@"; do
    set -- $p
    b=$(band "$1" "$2")
    out+=("config/paper_sec5_working.yaml$b@label=paper u1 x$1 u2 x$2" "config/paper_sec5_beyond.yaml$b@label=beyond u1 x$1 u2 x$2")
  done
  printf '%s\n' "${out[@]}"
}
mapfile -t U1 < <(specs "10 2.5" "12 2.5" "13 2.5" "15 2.5")
mapfile -t U2 < <(specs "15 1.6" "15 1.8" "15 2" "15 2.25")
mapfile -t BOTH < <(specs "4 4" "5 5" "6 6" "8 8" "10 10")
groups=("${@:-u1 u2 both}")
for g in ${groups[@]}; do
  case $g in
    u1) dobc-compare "${U1[@]}" -o $O/u1 --duration 25 --workers 2 -q ;;
    u2) dobc-compare "${U2[@]}" -o $O/u2 --duration 25 --workers 2 -q ;;
    both) dobc-compare "${BOTH[@]}" -o $O/both --duration 25 --workers 2 -q ;;
    *) echo "unknown group $g" >&2; exit 2 ;;
  esac
done
