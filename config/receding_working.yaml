# The receding-horizon controller (BEYOND the paper, docs/BEYOND_THE_PAPER.md section 6.8) on the
# Section 6 example (eq. 52) with the working band of paper_sec5_working.yaml (u1 x15, u2 x2.5):
#
#   dobc-launch --controller receding --config config/receding_working.yaml
#   ros2 launch dobc_ros dobc.launch.py controller:=receding config:=<share>/config/receding_working.yaml
#
# It is not the paper's scheme and not a silent change of it: the paper's controller is not run here.
# What differs from the paper, and why:
#   - the controller KNOWS the band (saturation_lower/upper, also given to it below): the paper's band is
#     unknown to its controller. A plan inside the band is what lets the loop get within 1.5x of the
#     omniscient bound of dobc-bound (section 6.6), where the paper's scheme stays at ~10x.
#   - the observer is eq. (16) driven by the input the plant applied (observer_drive: applied_input,
#     section 1): there is no virtual control u_r to drive eq. (46) with.
#   - the reference is previewed over the horizon: the controller evaluates the reference_* parameters
#     itself (the reference generator still publishes y_d for echo and bags).
# The receding_* values are those of the runs of section 6.6-6.7 (interval 50 ms, horizon 20 = 1 s,
# replanning every interval, nominal model, each plan acting 10 ms after its state, planned from the
# predicted state): 1.53 / 1.33 x the bound there (max |e| / RMS after 5 s), in the offline loop.
# Everything the plant and the observer get is as in paper_sec5_working.yaml, except observer_drive.
/**:
  ros__parameters:
    plant: chen2014_eq52
    n: 2
    m: 2
    control_rate: 1000.0
    initial_state: [0.0, 0.1, -0.1, 0.1]        # x(0) as printed; the controller's first plan starts from it
    saturation_lower: [-30.0, -3.75]            # paper_sec5_working.yaml's band (x15, x2.5 of the printed)
    saturation_upper: [27.0, 3.0]
    initial_disturbance_estimate: [0.0, 0.1]    # Dhat(0) as printed (the observer's, and the first plan's)
    reference_type: sines                       # y_d of Section 6, previewed by the controller
    reference_amplitudes: [0.8, -0.5, 0.5, 0.5]
    reference_frequencies: [1.0, 0.5, 1.0, 0.5]
    reference_phases: [0.0, 0.0, 0.0, 0.0]
    reference_offsets: [0.0, 0.0]
/**/plant_simulator:
  ros__parameters:
    integration_step: 0.001                     # RK4 H = 1 ms
    uncertainty_gain: 1.0                       # dF as printed
    disturbance_gain: 1.0                       # d as printed
/**/disturbance_observer:
  ros__parameters:
    observer_gain: [200.0]                      # K = 200 I as printed
    observer_drive: applied_input               # eq. (16) with u = sat(v), section 1: the receding controller has no u_r
/**/receding_controller:
  ros__parameters:
    receding_interval: 0.05                     # h: the plan is piecewise constant on 50 ms
    receding_horizon: 20                        # N: H = 1 s of preview
    receding_replan: 1                          # a new plan every interval
    receding_substeps: 4                        # RK4 substeps per interval in the planner
    receding_model: nominal                     # F + G u + Dhat held over the horizon
    receding_compute_delay: 0.01                # a plan acts 10 ms after its state (2x its measured CPU, section 6.6)
    receding_compensate_delay: true             # planned from the state predicted for then
    # receding_damping: its default 1e-9 (1e-6 is reported worse in section 6.6)
    receding_iterations: 1                      # one Gauss-Newton step per plan (real-time iteration)
