# Two-link planar manipulator (Slotine & Li 1991, Example 9.2) under the Section 5 scheme.
# docs/PLANTS.md describes the plant, docs/ABLATIONS.md compares this config with its ablations.
#
# Plant: horizontal plane (g = 0, as in Slotine & Li), x = [q1, q2, q1', q2'] [rad, rad/s], u = tau [N m].
# The controller's model F = -M^-1 C q', G = M^-1 is the nominal arm (m1 = 1, me = 2, l1 = 1, lc1 = 0.5,
# lce = 0.6, I1 = 0.12, Ie = 0.25, delta_e = pi/6). The true arm carries a 20 % heavier payload
# (model_error = 0.2: me and Ie x 1.2) and a torque disturbance tau_d(t) (docs/PLANTS.md).
# G = M^-1 is invertible everywhere, so this is a well-posed plant: section4 works too.
/**:
  ros__parameters:
    plant: two_link_arm
    n: 2
    m: 2
    control_rate: 1000.0
/**/plant_simulator:
  ros__parameters:
    initial_state: [0.0, 0.0, 0.0, 0.0]         # at rest, q = 0; the reference starts at q2d(0) = 0.38 rad
    saturation_lower: [-20.0, -8.0]              # torque limits [N m]; they bind during the first 1.4 s (docs/ABLATIONS.md)
    saturation_upper: [20.0, 8.0]
    integration_step: 0.001
    uncertainty_gain: 1.0
    disturbance_gain: 1.0
    model_error: 0.2                             # true payload me, Ie = 1.2 x the model's
/**/disturbance_observer:
  ros__parameters:
    observer_gain: [100.0]                       # K = 100 I
    initial_disturbance_estimate: [0.0, 0.0]
    observer_drive: virtual_control              # eq. (46)
/**/adaptive_fuzzy_controller:
  ros__parameters:
    scheme: section5
    k: [5.0]                                     # e_s = e' + 5 e
    gamma: 5.0                                   # error poles at -5, -5 (Kp = 25, Kd = 10)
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
    reference_type: sines                        # q1d = sin(t) - 0.3 sin(2t), q2d = 0.8 sin(1.2 t + 0.5) [rad]
    reference_amplitudes: [1.0, -0.3, 0.8, 0.0]
    reference_frequencies: [1.0, 2.0, 1.2, 1.0]
    reference_phases: [0.0, 0.0, 0.5, 0.0]
    reference_offsets: [0.0, 0.0]
