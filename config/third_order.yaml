# A third-order MIMO plant (n = 3, m = 2) under the Section 5 scheme: e_s = e'' + k_1 e' + k_0 e (eq. 28)
# with two coefficients, tau = y_d''' + gamma e_s + k_1 e'' + k_0 e' (eqs. 29, 31). docs/PLANTS.md gives
# F, G, dF and d; G is invertible everywhere (det G >= 1.38).
# State x = [y1, y2, y1', y2', y1'', y2''].
/**:
  ros__parameters:
    plant: third_order_2dof
    n: 3
    m: 2
    control_rate: 1000.0
/**/plant_simulator:
  ros__parameters:
    initial_state: [0.2, -0.1, 0.0, 0.0, 0.0, 0.0]
    saturation_lower: [-1.0, -1.0]              # binds on u2 during the first 0.5 s
    saturation_upper: [1.0, 1.0]
    integration_step: 0.001
    uncertainty_gain: 1.0
    disturbance_gain: 1.0
/**/disturbance_observer:
  ros__parameters:
    observer_gain: [100.0]
    initial_disturbance_estimate: [0.0, 0.0]
    observer_drive: virtual_control
/**/adaptive_fuzzy_controller:
  ros__parameters:
    scheme: section5
    k: [4.0, 4.0]                                # e_s = e'' + 4 e' + 4 e: s^2 + 4 s + 4 = (s + 2)^2
    gamma: 2.0                                   # error poles at -2, -2, -2
    beta: 0.002
    adaptation_gain: [0.01]
    delta: 0.0005
    fuzzy_centres: [-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5]
    fuzzy_widths: [2.0]
    fuzzy_rules: diagonal
    initial_weights: [0.0]
    use_observer: true
    use_fuzzy: true
/**/reference_generator:
  ros__parameters:
    reference_type: sines                        # y1d = 0.5 sin(0.8 t), y2d = 0.4 sin(0.5 t + 0.5) + 0.1 sin(1.5 t)
    reference_amplitudes: [0.5, 0.0, 0.4, 0.1]
    reference_frequencies: [0.8, 1.0, 0.5, 1.5]
    reference_phases: [0.0, 0.0, 0.5, 0.0]
    reference_offsets: [0.0, 0.0]
