# Near-singular input gain: two coupled damped pendulums with G(x) = R(phi) diag(1, eps) R(phi)^T,
# phi = x11 + x12, eps = gain_determinant (docs/PLANTS.md). det G = eps and sigma_min(G) = eps at every
# state; the weak input direction turns with the state. eps = 1 is the well-posed plant G = I.
# Here eps = 0.05, so sigma_min^2 = 0.0025: compare delta below / at / above it in docs/ABLATIONS.md.
/**:
  ros__parameters:
    plant: near_singular_2dof
    n: 2
    m: 2
    control_rate: 1000.0
/**/plant_simulator:
  ros__parameters:
    initial_state: [0.0, 0.0, 0.0, 0.0]
    saturation_lower: [-20.0, -20.0]             # binds on the weak direction during the transient
    saturation_upper: [20.0, 20.0]
    integration_step: 0.001
    uncertainty_gain: 1.0
    disturbance_gain: 1.0
    gain_determinant: 0.05                       # det G = sigma_min(G) = 0.05 along every path
/**/disturbance_observer:
  ros__parameters:
    observer_gain: [100.0]
    initial_disturbance_estimate: [0.0, 0.0]
    observer_drive: virtual_control
    gain_determinant: 0.05                       # the observer's model G needs it too
/**/adaptive_fuzzy_controller:
  ros__parameters:
    scheme: section5
    k: [4.0]                                     # e_s = e' + 4 e
    gamma: 4.0
    beta: 0.002
    adaptation_gain: [0.01]
    delta: 0.0025                                # = sigma_min^2: the regularised inverse delivers half of u_r in the weak direction
    fuzzy_centres: [-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5]
    fuzzy_widths: [2.0]
    fuzzy_rules: diagonal
    initial_weights: [0.0]
    use_observer: true
    use_fuzzy: true
    gain_determinant: 0.05                       # the controller's model G needs it too
/**/reference_generator:
  ros__parameters:
    reference_type: sines                        # y1d = 0.6 sin(0.8 t), y2d = 0.5 sin(0.6 t + 1) - 0.2 sin(1.4 t)
    reference_amplitudes: [0.6, 0.0, 0.5, -0.2]
    reference_frequencies: [0.8, 1.0, 0.6, 1.4]
    reference_phases: [0.0, 0.0, 1.0, 0.0]
    reference_offsets: [0.0, 0.0]
