# BEYOND THE PAPER: config/manipulator.yaml with the observer driven by the applied torque
# (observer anti-windup, docs/BEYOND_THE_PAPER.md §1). NOT the paper's scheme; the paper's own stays
# config/manipulator.yaml.
#
# The one change against manipulator.yaml (marked BEYOND):
#   observer_drive: applied_input. The observer is eq. (16) driven by G(x) u with u = sat(v), the torque
#   the arm actually received (in the node suite the plant's applied_input topic; on a robot its
#   reported effort). With eq. (46)'s drive u_r the observer integrates the saturation error
#   G(x)(u - v) while the torque limits bind, and Dhat winds up (|Dhat| reaches 1e5 with the
#   +-12 / +-5 N m band, docs/BEYOND_THE_PAPER.md §4.4). Found by the report's diagnosis of the
#   wind-up (docs/REPRODUCTION.md, "Observer wind-up under saturation"), not by a sweep; every gain
#   is left as in manipulator.yaml. The arm's G (the inverse inertia) is never singular, so the
#   regularisation residue that eq. (46) also absorbs is ~0 here (delta = 5e-4).
# Everything else is as in config/manipulator.yaml, whose header describes the plant and the gains.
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
    observer_drive: applied_input                # BEYOND: eq. (16) with the applied torque sat(v), see above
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
