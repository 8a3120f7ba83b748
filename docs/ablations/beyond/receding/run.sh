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
# realisable, with a state-dependent model of dF + d learned on line (quadratic monomials, RLS, memory 10 s;
# docs/BEYOND_THE_PAPER.md §6.4): H = 2, 3, 4, 5 s
for N in 40 60 80 100; do $PY --band printed --model learned --horizon $N > printed_learned_N${N}_r1.log 2>&1; done
# the same with a cubic basis (35 features), H = 4 and 5 s
for N in 80 100; do $PY --band printed --model learned --horizon $N --learn-degree 3 > printed_learned_N${N}_r1_deg3.log 2>&1; done
$PY --band working --model learned --horizon 20 > working_learned_N20_r1.log 2>&1   # H = 1 s
# the next horizon of the sweep, H = 6 s (run in a later session, after the four above): learned, and true as its reference
$PY --band printed --model learned --horizon 120 > printed_learned_N120_r1.log 2>&1
$PY --band printed --model true --horizon 120 > printed_true_N120_r1.log 2>&1
# a controller that has run the task once before (docs/BEYOND_THE_PAPER.md §6.5; a later session): the learned fit
# starts from the log (x, Dhat every 20 ms) of the from-scratch case of the same horizon, replayed through the
# same least squares; H = 3-6 s (not 1-2 s: there even the controller that knows dF and d is > 2x the bound)
for N in 60 80 100 120; do
  $PY --band printed --model learned --horizon $N --learn-from printed_learned_N${N}_r1.csv \
    > printed_learned_N${N}_r1_from-printed_learned_N${N}_r1.log 2>&1
done
# and H = 5 s started from another controller's log (H = 3 s): does the result need its own earlier trajectory?
$PY --band printed --model learned --horizon 100 --learn-from printed_learned_N60_r1.csv \
  > printed_learned_N100_r1_from-printed_learned_N60_r1.log 2>&1
# tried and stopped by hand at t ~ 8 s (2-10 s per solve): printed_true_N40_r1_minimax.partial.txt
# $PY --band printed --model true --horizon 40 --objective minimax
$PY --band working --model nominal --horizon 40              # H = 2 s
$PY --band working --model nominal --horizon 20 --replan 2   # replanning every 0.1 s
python run.py --table   # -> metrics.md
# the narrowest band with max |e| <= 0.05 after 5 s (issue 16 §3 goal 3; docs/BEYOND_THE_PAPER.md §6.3):
# --band-scale S1 S2 scales u1's and u2's ends of the printed band; outputs in band/, logs band/<case>.log
# (run two at a time by hand on 2 cores; N20 = H 1 s, N40 = H 2 s)
for s in "5 5 20" "5.5 5.5 20" "6 6 20" "5 5 40" "5.5 5.5 40" "6 6 40" "7 7 40" "8 8 40" \
         "5 2.5 20" "5.5 2.5 20" "6 2.5 20" "6.5 2.5 20" "7.5 2.5 20" "5 2.5 40" "5.5 2.5 40" "6 2.5 40" "6.5 2.5 40" \
         "15 1.25 20" "15 1.4 20" "15 1.5 20" "15 1.6 20" "15 1.75 20" "15 1.25 40" "15 1.4 40" "15 1.5 40"; do
  set -- $s
  $PY --band-scale "$1" "$2" --horizon "$3" > "band/u1x$1_u2x$2_nominal_N$3_r1.log" 2>&1
done
python run.py --table-band   # -> band/metrics.md
# the bound with u2 x2.5 at u1 x4 and x4.5 (h = 0.05 s, 3 starts), to narrow its bracket (x3, x5] of §4.3:
# for s in 4 4.5; do (cd ../../../.. && dobc-bound --config config/paper_sec5.yaml --objective minimax --duration 25 \
#   --transient 5 --band-scale $s 2.5 --starts 3 --no-halving --window 0 \
#   --json docs/ablations/beyond/receding/band/bound_u1x${s}_u2x2.5_starts3.json); done
# real-time iteration (docs/BEYOND_THE_PAPER.md §6.6; a later session): the cases above again with --solver rti (one
# Gauss-Newton step per plan, dobc_ros.analysis.rti), each written as <case>_rti.*; run two at a time by hand
for s in "working nominal 20" "working true 20" "working nominal 40" "working learned 20" \
         "printed nominal 20" "printed nominal 40" "printed nominal 60" "printed nominal 80" "printed held 80" \
         "printed true 20" "printed true 40" "printed true 60" "printed true 80" "printed true 100" "printed true 120" \
         "printed learned 40" "printed learned 60" "printed learned 80" "printed learned 100" "printed learned 120"; do
  set -- $s
  $PY --band "$1" --model "$2" --horizon "$3" --solver rti
done
$PY --band working --model nominal --horizon 20 --replan 2 --solver rti
$PY --band working --model nominal --horizon 20 --solver rti --rti-iterations 3
for N in 60 80 100 120; do $PY --band printed --model learned --horizon $N --learn-from printed_learned_N${N}_r1.csv --solver rti; done
$PY --band printed --model learned --horizon 100 --learn-from printed_learned_N60_r1.csv --solver rti
$PY --band printed --model learned --horizon 120 --learn-from printed_learned_N100_r1.csv --solver rti
for s in "5 5" "5.5 5.5" "6 6" "5 2.5" "5.5 2.5" "6 2.5" "6.5 2.5" "15 1.25" "15 1.4" "15 1.5" "15 1.6"; do
  set -- $s
  $PY --band-scale "$1" "$2" --horizon 20 --solver rti
done
# three steps per plan on the narrowest band's two points RTI failed (run after seeing the one-step results)
$PY --band-scale 6 2.5 --horizon 20 --solver rti --rti-iterations 3
$PY --band-scale 15 1.5 --horizon 20 --solver rti --rti-iterations 3
# the same first 22 cases with the planner's damping at 1e-6 instead of 1e-9 (run first, before 1e-9 was made the
# default; each written as <case>_rti_damp1e-06.*): add --rti-damping 1e-6 to the lines above
# the plan's computing time in the loop: each plan reaches the plant d late (the previous input held meanwhile),
# without and with planning from the state predicted for t_k + d (--compensate-delay)
for d in 0.005 0.01 0.02; do
  $PY --band working --model nominal --horizon 20 --solver rti --compute-delay $d
  $PY --band working --model nominal --horizon 20 --solver rti --compute-delay $d --compensate-delay
done
$PY --band working --model nominal --horizon 20 --compute-delay 0.01 --compensate-delay   # IPOPT, the same delay
$PY --band-scale 5.5 5.5 --horizon 20 --solver rti --compute-delay 0.01
$PY --band-scale 5.5 5.5 --horizon 20 --solver rti --compute-delay 0.01 --compensate-delay
$PY --band printed --model nominal --horizon 40 --solver rti --compute-delay 0.01
$PY --band printed --model nominal --horizon 40 --solver rti --compute-delay 0.01 --compensate-delay
$PY --band printed --model learned --horizon 100 --learn-from printed_learned_N100_r1.csv --solver rti --compute-delay 0.01 --compensate-delay
$PY --band printed --model learned --horizon 100 --learn-from printed_learned_N100_r1.csv --solver rti --compute-delay 0.025 --compensate-delay
python run.py --table-rti      # -> rti.md
python run.py --table-band     # -> band/metrics.md
bash rti_timing.sh > rti_timing.txt   # CPU per plan from outside the process
# Monte-Carlo on dobc-montecarlo's draws (docs/BEYOND_THE_PAPER.md §6.7): -> mc/
python montecarlo.py --band working --runs 100 --seed 1 --solver rti --compute-delay 0.01 --compensate-delay
python montecarlo.py --band printed --runs 40 --seed 1 --solver rti --model nominal --horizon 40
python montecarlo.py --from-json mc/mc_printed_nominal_N40_rti_runs40_seed1.json --thresholds 0.592
python montecarlo.py --band printed --runs 40 --seed 1 --solver rti --model learned --horizon 120 --thresholds 0.592
(cd ../../../.. && for c in paper_sec5_working paper_sec5_beyond; do
  dobc-montecarlo config/$c.yaml --runs 100 --seed 1 --duration 25 --workers 2 -o docs/ablations/beyond/receding/mc/$c -q; done
  dobc-montecarlo config/paper_sec5.yaml --runs 40 --seed 1 --duration 25 --workers 2 -o docs/ablations/beyond/receding/mc/paper_sec5 -q)
