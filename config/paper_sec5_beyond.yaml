# BEYOND THE PAPER: config/paper_sec5_working.yaml plus the no-double-counting fix of
# docs/BEYOND_THE_PAPER.md. NOT the paper's scheme: the paper's own stays config/paper_sec5.yaml
# (literal) and config/paper_sec5_working.yaml (the working band).
#
# The one change against paper_sec5_working.yaml (marked BEYOND):
#   observer_fuzzy_drive: true. The observer of eq. (46) is driven by u_r + W^T phi instead of u_r,
#   so that Dhat estimates D - W^T phi and W^T phi is no longer counted twice (once in eq. 48, once
#   inside Dhat). Derivation: docs/BEYOND_THE_PAPER.md §2. Found by the report's own diagnosis
#   (docs/REPRODUCTION.md, "The fuzzy term is counted twice"), not by a sweep; every gain is left as in
#   paper_sec5_working.yaml. Effect (dobc-compare, docs/ablations/beyond/working/): the steady bias
#   e = W^T phi / (k0 gamma) = 0.022 is gone, RMS e after 5 s 0.0233 / 0.0222 -> 0.0076 / 0.0032.
#   Higher gains (k0 = gamma = 10) diverge with this drive at the x22 = 0 crossings; with
#   observer_drive applied_input they do not (docs/BEYOND_THE_PAPER.md §1, §4.1), but they do not lower the
#   max |e| either.
/**:
  ros__parameters:
    plant: chen2014_eq52
    n: 2
    m: 2
    control_rate: 1000.0
/**/plant_simulator:
  ros__parameters:
    initial_state: [0.0, 0.1, -0.1, 0.1]        # x11, x12, x21, x22 as printed
    saturation_lower: [-30.0, -3.75]            # CHANGED from [-2.0, -1.5] (x15, x2.5), see 3.
    saturation_upper: [27.0, 3.0]               # CHANGED from [1.8, 1.2]   (x15, x2.5), see 3.
    integration_step: 0.001                     # RK4 H = 1 ms
    uncertainty_gain: 1.0                       # dF as printed
    disturbance_gain: 1.0                       # d as printed
/**/disturbance_observer:
  ros__parameters:
    observer_gain: [200.0]                      # K = 200 I as printed
    initial_disturbance_estimate: [0.0, 0.1]    # "d1 = 0, d2 = 0.1" read as Dhat(0)
    observer_drive: virtual_control             # eq. (46): driven by u_r
    observer_fuzzy_drive: true                  # BEYOND: drive u_r + W^T phi (no double counting), see above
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
    observer_fuzzy_drive: true                  # BEYOND: the controller publishes W^T phi (fuzzy_term) for the observer's drive
/**/reference_generator:
  ros__parameters:
    reference_type: sines                       # y1d = 0.5(1.6 sin t - sin 0.5t), y2d = 0.5(sin t + sin 0.5t)
    reference_amplitudes: [0.8, -0.5, 0.5, 0.5]
    reference_frequencies: [1.0, 0.5, 1.0, 0.5]
    reference_phases: [0.0, 0.0, 0.0, 0.0]
    reference_offsets: [0.0, 0.0]
