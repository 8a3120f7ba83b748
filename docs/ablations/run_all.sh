#!/usr/bin/env bash
# Regenerates every table and figure of docs/ABLATIONS.md (about 10 minutes on 2 cores).
# Run from the repository root: bash docs/ablations/run_all.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
O=docs/ablations

# 1. the paper's plant, eq. (52), with the working Section 6 configuration
dobc-compare config/paper_sec5_working.yaml --ablations \
  "config/paper_sec5_working.yaml@initial_weights=[0.0]@label=full, W(0) = 0" \
  --duration 25 -o $O/paper -q

# 2. two-link manipulator (well-posed, invertible G = M^-1)
dobc-compare config/manipulator.yaml --ablations \
  "config/manipulator.yaml@use_observer=false@adaptation_gain=[100.0]@label=no observer, Lambda = 100 I" \
  --duration 20 -o $O/manipulator -q

# 2b. manipulator: how tight a band the scheme survives (full scheme and the computed-torque baseline)
dobc-compare "config/manipulator.yaml@label=full, band 20/8" \
  "config/manipulator.yaml@scheme=computed_torque@label=computed torque, band 20/8" \
  "config/manipulator.yaml@saturation_lower=[-12.0,-5.0]@saturation_upper=[12.0,5.0]@label=full, band 12/5" \
  "config/manipulator.yaml@saturation_lower=[-12.0,-5.0]@saturation_upper=[12.0,5.0]@scheme=computed_torque@label=computed torque, band 12/5" \
  --duration 20 -o $O/manipulator_band -q

# 3. near-singular plant: ablations, then delta against sigma_min(G)^2 = 0.0025 at two bands
dobc-compare config/near_singular.yaml --ablations \
  "config/near_singular.yaml@gain_determinant=1.0@label=well-posed (det G = 1)" \
  --duration 20 -o $O/near_singular -q
dobc-compare "config/near_singular.yaml@delta=0.0001@label=delta 1e-4" "config/near_singular.yaml@label=delta 2.5e-3" \
  "config/near_singular.yaml@delta=0.05@label=delta 0.05" "config/near_singular.yaml@delta=0.5@label=delta 0.5" \
  --duration 20 -o $O/near_singular_delta_band20 -q
dobc-compare "config/near_singular.yaml@delta=0.0001@label=delta 1e-4" "config/near_singular.yaml@label=delta 2.5e-3" \
  "config/near_singular.yaml@delta=0.05@label=delta 0.05" "config/near_singular.yaml@delta=0.5@label=delta 0.5" \
  --set "saturation_lower=[-10.0,-10.0]" --set "saturation_upper=[10.0,10.0]" \
  --duration 20 -o $O/near_singular_delta_band10 -q

# 4. third-order plant (n = 3, e_s = e'' + k_1 e' + k_0 e)
dobc-compare config/third_order.yaml --ablations --duration 20 -o $O/third_order -q

# 5. Monte-Carlo robustness (docs/ABLATIONS.md, "Robustness")
dobc-montecarlo config/paper_sec5_working.yaml --runs 20 --seed 1 --duration 10 -o $O/mc_paper -q
dobc-montecarlo config/manipulator.yaml --runs 40 --seed 1 --duration 10 -o $O/mc_manipulator -q
dobc-montecarlo config/third_order.yaml --runs 40 --seed 1 --duration 10 -o $O/mc_third_order -q
