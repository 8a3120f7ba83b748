# Chen, Chen & Wu (2014), Section 6, exactly as printed (LITERAL: this diverges, see docs/REPRODUCTION.md).
# A ROS 2 parameters file: `dobc-sim --config` reads it, and the nodes load it with
#   --ros-args --params-file config/paper_sec5.yaml
# Readings of ambiguous text (see docs/REPRODUCTION.md, "Readings"):
#   "k1 = 200"      -> k = [k_0] = [200] (n = 2 has one coefficient)
#   "d1 = 0, d2 = 0.1" -> initial observer estimate Dhat(0) = [0, 0.1]
#   "W = 0.2"       -> every entry of W(0) is 0.2
#   u1min = -2.0 etc. -> the band u1 in [-2.0, 1.8], u2 in [-1.5, 1.2]
#   "/4" in the memberships -> sigma^2 = 4 (sigma = 2); rule j = set j on every input (7 rules)
/**:
  ros__parameters:
    plant: chen2014_eq52
    n: 2
    m: 2
    control_rate: 1000.0        # Hz; the paper gives no step; 1 kHz with RK4
/**/plant_simulator:
  ros__parameters:
    initial_state: [0.0, 0.1, -0.1, 0.1]   # [x11, x12, x21, x22]
    saturation_lower: [-2.0, -1.5]
    saturation_upper: [1.8, 1.2]
    integration_step: 0.001
    uncertainty_gain: 1.0
    disturbance_gain: 1.0
    divergence_bound: 1000.0
/**/disturbance_observer:
  ros__parameters:
    observer_gain: [200.0]                 # K = 200 I
    initial_disturbance_estimate: [0.0, 0.1]
    observer_drive: virtual_control        # eq. (46)
/**/adaptive_fuzzy_controller:
  ros__parameters:
    scheme: section5                       # eqs. (41), (48), (51)
    k: [200.0]
    gamma: 50.0
    beta: 0.002
    adaptation_gain: [0.01]                # Lambda = 0.01 I_7
    delta: 0.05
    fuzzy_centres: [-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5]
    fuzzy_widths: [2.0]
    fuzzy_rules: diagonal
    initial_weights: [0.2]
    use_observer: true
    use_fuzzy: true
/**/reference_generator:
  ros__parameters:
    reference_type: sines                  # y1d = 0.5(1.6 sin t - sin 0.5t), y2d = 0.5(sin t + sin 0.5t)
    reference_amplitudes: [0.8, -0.5, 0.5, 0.5]
    reference_frequencies: [1.0, 0.5, 1.0, 0.5]
    reference_phases: [0.0, 0.0, 0.0, 0.0]
    reference_offsets: [0.0, 0.0]
