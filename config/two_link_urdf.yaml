# The two-link arm as a robot: the controller's and observer's model comes from a URDF
# (models/two_link_arm.urdf, Pinocchio), the simulated robot is MuJoCo (models/two_link_arm.xml).
# docs/ROBOTS.md describes both models and how this file was tuned.
#
#   dobc-sim --config config/two_link_urdf.yaml -o run.csv
#
# Model paths: package://dobc_ros/models/... is the file in this checkout or in <prefix>/share/dobc_ros/models
# (where setup.py installs them); a plain path is relative to the working directory.
#
# plant: urdf        -> every node's model: F = -M(q)^-1 h(q, q'), G = M(q)^-1 of the URDF (the nominal arm,
#                       = plant two_link_arm: Slotine & Li's arm, horizontal plane)
# true_plant: mujoco -> the plant simulator steps MuJoCo instead (plant_simulator-only parameter):
#                       the same arm with a 0.5 kg payload at the tool, joint damping 0.3 N m s/rad and
#                       dry friction 0.2 N m that the URDF does not have (docs/ROBOTS.md).
# joints: the controlled joints, in the order of x = [q; q'] and of the command; the names the URDF, the MJCF
#         and the robot's /joint_states use.
# robot_interface: joint_states -> the node suite speaks ros2_control's conventions (docs/ROBOTS.md): the state
#         is sensor_msgs/JointState on /joint_states, the controller sends the saturated torque as
#         std_msgs/Float64MultiArray on /effort_controller/commands, and the plant simulator plays the robot
#         (the same code as the mujoco_robot executable). dobc-sim ignores it (in-process).
/**:
  ros__parameters:
    plant: urdf
    n: 2
    m: 2
    control_rate: 1000.0
    joints: [shoulder, elbow]
    robot_interface: joint_states
    # torque limits [N m]: the robot's (plant simulator) and, on the robot interface, the controller's own
    # saturation (no simulator between it and a robot). Those of config/manipulator.yaml (+-20, +-8) are too
    # small for the heavier arm starting from rest: both inputs saturate for most of the first second, D-hat
    # integrates the saturation error (wind-up) and the run diverges (measured with this file and +-20/+-8:
    # saturated fraction 0.93, |e| > 50 rad). With +-40/+-20 they bind 1 % of the time (docs/ROBOTS.md).
    saturation_lower: [-40.0, -20.0]
    saturation_upper: [40.0, 20.0]
/**/plant_simulator:
  ros__parameters:
    true_plant: mujoco
    mjcf_file: package://dobc_ros/models/two_link_arm.xml
    use_mjcf_timestep: false                     # MuJoCo steps at integration_step (= the MJCF's 1 ms)
    integration_step: 0.001                      # one MuJoCo step (implicitfast) per 1 kHz control period
    initial_state: [0.0, 0.0, 0.0, 0.0]          # at rest, q = 0; the reference starts at q2d(0) = 0.38 rad
    uncertainty_gain: 1.0                        # the MJCF's damping and friction as written
    disturbance_gain: 1.0                        # the wrench below as written
    # an external push on the payload, 2 N along +y for 0.5 s at t = 12 s (MuJoCo xfrc_applied)
    wrench_body: payload
    wrench: [0.0, 2.0, 0.0, 0.0, 0.0, 0.0]
    wrench_profile: pulse
    wrench_start: 12.0
    wrench_duration: 0.5
# Tuning. The observer and controller gains below are those of config/manipulator.yaml (the same arm with a
# 20 % payload error in the library plant) unchanged; only the torque limits above were changed, and only after
# the run from rest diverged with the old ones. Measured with this file (dobc-sim, 25 s, docs/ROBOTS.md): after
# 5 s, RMS e = 0.00054 / 0.0017 rad and max |e| = 0.0014 / 0.0042 rad, saturated 1 % of the samples.
/**/disturbance_observer:
  ros__parameters:
    urdf_file: package://dobc_ros/models/two_link_arm.urdf
    observer_gain: [100.0]                       # K = 100 I
    initial_disturbance_estimate: [0.0, 0.0]
    observer_drive: virtual_control              # eq. (46)
/**/adaptive_fuzzy_controller:
  ros__parameters:
    urdf_file: package://dobc_ros/models/two_link_arm.urdf
    scheme: section5
    k: [5.0]                                     # e_s = e' + 5 e
    gamma: 5.0                                   # error poles at -5, -5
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
