# dobc-sim --config examples/plant_plugin/pendulum.yaml, once the plug-in is installed (pip install examples/plant_plugin)
/**:
  ros__parameters:
    plant: pendulum          # the entry-point name
    n: 2
    m: 1
    control_rate: 1000.0
/**/plant_simulator:
  ros__parameters:
    initial_state: [0.5, 0.0]
    saturation_lower: [-8.0]
    saturation_upper: [8.0]
/**/disturbance_observer:
  ros__parameters:
    observer_gain: [50.0]
    initial_disturbance_estimate: [0.0]
/**/adaptive_fuzzy_controller:
  ros__parameters:
    k: [4.0]
    gamma: 4.0
    delta: 0.0005
    initial_weights: [0.0]
/**/reference_generator:
  ros__parameters:
    reference_amplitudes: [1.0]
    reference_frequencies: [1.0]
    reference_phases: [0.0]
    reference_offsets: [0.0]
