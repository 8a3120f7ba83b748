# REAL-TIME variant of config/paper_sec5_working.yaml, for `dobc-launch --mode realtime`.
# One change from the working configuration:
#   control_rate 1000 -> 200 Hz: four Python processes (plus the recorder) on 2 shared cores answer only part
#     of the periods at 1 kHz (measured: 35 % of 8000 periods had a command; the run tracks, RMS e after 2 s
#     0.033 / 0.025 against the sampled simulation's 0.022 / 0.023, max 0.075). At 200 Hz every period is
#     answered: RMS 0.0218 / 0.0229 against 0.0219 / 0.0229; at 500 Hz 73 % of the periods, RMS 0.021 / 0.025.
#     Measured with the default sample-driven nodes and EventsExecutor (docs/PERFORMANCE.md, "Real time").
#   (An earlier version also lowered K to 20: the plant stamped each tick with its ROS time but advanced one
#   period per tick, so late ticks put the observer and the reference ahead of the plant and K = 200 degraded.
#   With the plant's time locked to the wall clock K = 200 tracks, as above: bench/realtime_tracking.py.)
# Chen, Chen & Wu (2014), Section 6 example (eq. 52) with the Section 5 controller
# (eqs. 41, 46-48, 51): the closest configuration found under which the scheme stays
# bounded over 0-25 s, tracks with errors of the order of Fig. 3 and visibly saturates
# both inputs.
#
# The printed settings do NOT work: they diverge at t = 1.33 s (sampled and continuous).
# Evidence and the sweep behind every change: docs/reproduction/FINDINGS.md, produced by
# `python docs/reproduction/study.py`.
#
# Four printed settings are changed (marked CHANGED); everything else is as printed.
#   1. k0 200 -> 3 and gamma 50 -> 3. The error dynamics are e'' + (k0+gamma) e' + k0 gamma e = 0,
#      poles at -k0 and -gamma. With poles at -200/-50, the initial error alone asks for an
#      acceleration of ~1e3 while the band delivers O(1), so both inputs are pinned from the first
#      sample and the observer winds up. With the band below, k0 = gamma in {1, 2, 3, 5, 7} all
#      work; 3 is the middle of that range. (200, 50) fails with every band tried, up to x15.
#   2. delta 0.05 -> 0.0005. sigma_min(G) < sqrt(0.05) for 70 % of the reference path. There the
#      regularised inverse delivers only sigma^2/(sigma^2+delta) of u_r, the observer integrates
#      the rest (eq. 44), and the state gets stuck near the singular set. This breaks the loop
#      even with no saturation at all. delta in [1e-4, 2e-3] works; 5e-3 and 0.05 do not.
#   3. Saturation band widened: u1 [-2, 1.8] -> [-30, 27] (x15), u2 [-1.5, 1.2] -> [-3.75, 3.0] (x2.5).
#      Along the reference the input that tracks exactly, u*, is outside the printed band 69 % of
#      the time for u1 and 18 % for u2. Between t = 3 and 5 s the required acceleration cannot be
#      reached inside the band, and the state is pushed into the finite-escape region of
#      x11'' = (1 + x11^2) x21 + ... . No configuration tried with the printed band (252-run
#      sweep) survives past about 5 s. Neither does a controller with perfect knowledge that picks
#      the best input inside the band at each instant. u1 needs about x10 (x7 fails) and u2 about
#      x2 (x1.5 fails); x15 / x2.5 sit inside the working region. Both inputs still saturate
#      (about 13 % / 5 % of samples).
# Kept as printed: K = 200 I, Lambda = 0.01 I7, beta = 0.002, W0 = 0.2 (every entry), x0, Dhat0,
# the fuzzy sets, the reference, 1 kHz / RK4 H = 1 ms.
/**:
  ros__parameters:
    plant: chen2014_eq52
    n: 2
    m: 2
    control_rate: 200.0                         # CHANGED for real time (see the head of this file)
/**/plant_simulator:
  ros__parameters:
    initial_state: [0.0, 0.1, -0.1, 0.1]        # x11, x12, x21, x22 as printed
    saturation_lower: [-30.0, -3.75]            # CHANGED from [-2.0, -1.5] (x15, x2.5), see 3.
    saturation_upper: [27.0, 3.0]               # CHANGED from [1.8, 1.2]   (x15, x2.5), see 3.
    integration_step: 0.001                     # RK4 H = 1 ms (5 substeps per 5 ms period)
    uncertainty_gain: 1.0                       # dF as printed
    disturbance_gain: 1.0                       # d as printed
/**/disturbance_observer:
  ros__parameters:
    observer_gain: [200.0]                      # K = 200 I as printed
    initial_disturbance_estimate: [0.0, 0.1]    # "d1 = 0, d2 = 0.1" read as Dhat(0)
    observer_drive: virtual_control             # eq. (46): driven by u_r
/**/adaptive_fuzzy_controller:
  ros__parameters:
    scheme: section5                            # eqs. (41), (48), (51)
    k: [3.0]                                    # CHANGED from "k1 = 200" (read as k0), see 1.
    gamma: 3.0                                  # CHANGED from 50, see 1.
    beta: 0.002                                 # as printed
    adaptation_gain: [0.01]                     # Lambda = 0.01 I7 as printed
    delta: 0.0005                               # CHANGED from 0.05, see 2.
    fuzzy_centres: [-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5]
    fuzzy_widths: [2.0]                         # exp(-0.5 (x - c)^2 / 4): sigma^2 = 4
    fuzzy_rules: diagonal                       # 7 rules, matches Lambda = 0.01 I7
    initial_weights: [0.2]                      # "W = 0.2" as printed (||W(0)|| = 0.748, see FINDINGS on Fig. 6)
/**/reference_generator:
  ros__parameters:
    reference_type: sines                       # y1d = 0.5(1.6 sin t - sin 0.5t), y2d = 0.5(sin t + sin 0.5t)
    reference_amplitudes: [0.8, -0.5, 0.5, 0.5]
    reference_frequencies: [1.0, 0.5, 1.0, 0.5]
    reference_phases: [0.0, 0.0, 0.0, 0.0]
    reference_offsets: [0.0, 0.0]
