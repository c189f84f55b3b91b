# fo_smc for a short, stiff, light bare link (rho 0.3, l 0.6, EI 2, J0 0.001); J = 0.0226 kg m^2, first mode
# 14.0 Hz (88.0 rad/s).
# Tuned by `flexlink tune` with its defaults (170 s budget) from config/physical/fo_smc.yaml with
# this arm's physical parameters and without verify.require_friction_stable (the arm fails it;
# tune says so with exit 3): docs/design.md, "Any arm". Run against config/stiff_arm/plant_sim.yaml:
#   ros2 run flexlink_control fo_smc --ros-args --params-file config/stiff_arm/fo_smc.yaml
fo_smc:
  ros__parameters:
    model:
      source: physics
      omega: [20.53, 55.88, 101.36, 177.66, 286.84]
      phi_prime_0: [32.8184, 10.4096, 6.1588, 3.8529, 2.4422]
      phi_tip: [0.3214, -1.6407, 2.4586, -2.301, 2.1568]
      J: 0.0
      rho: 0.3
      length: 0.6
      EI: 2.0
      J0: 0.001
      m_p: 0.0
      J_p: 0.0
      zeta: 0.05
      design_modes: 2
    rate_hz: 1000.0
    surface:
      mode: auto
      auto_speed: 4.0
      auto_move: 0.39269908169872414
      gamma: [6.3461, 1.8134, 4.1048, 0.8301, -0.0635, -0.1765]
      poles_real: [-10.0, -20.0, -20.0, -40.0, -40.0]
      poles_imag: [0.0, 20.0, -20.0, 50.0, -50.0]
      k1: 67.71
      k2: 0.001
    observer:
      time_domain: continuous
      order: 5
      disturbance: true
      N: [-32.873052756544865, 0.0, 0.0, 0.0, 0.0, 0.0, -27.023862281812438, 0.0, 0.0, 0.0, 0.0, 0.0, -22.915961244118204,
        0.0, 0.0, 0.0, 0.0, 0.0, -25.011921984149037, 0.0, 0.0, 0.0, 0.0, 0.0, -47.43219158859777]
      L: [0.4401960130878096, 2.5867338074449493, 2.9313761625683927, -3.226561070218193, -0.7330061203023341, -1.775298430932584,
        0.15849596221052747, -2.0554339926762535, -1.5005511629404324, -0.9643206776240758]
      G: []
      D: []
      H: []
      T: []
    verify: {truth_modes: 5, require_truth_stable: true, require_delay_stable: true, require_friction_stable: false}
    control: {u_max: 0.5, boundary_layer: 0.0, rate_limit: 0.0}
    reference: {mode: regulation, target: 0.7853981633974483, initial: 0.0, step_time: 0.0, rate: 0.5,
      feedforward: quasi_static}  # the modes' deflection in x_d (tracking; docs/design.md)
    joints:
      hub: hub
      tip: tip
      command: [hub]
    measurement:
      # the node whose /joint_states are the arm's: on hardware, your driver (for example
      # joint_state_broadcaster); empty: refuse to guess between several publishers
      source_node: plant_sim
