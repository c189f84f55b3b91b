# fo_smc for issue 11's payload arm: the paper's link material doubled (rho 1), a heavy hub (J0 0.1) and a payload
# (m_p 0.1, J_p 0.005); J = 0.538 kg m^2, first mode 1.0 Hz (6.31 rad/s).
# Tuned by `flexlink tune` with its defaults (170 s budget) from config/physical/fo_smc.yaml with
# this arm's physical parameters and without verify.require_friction_stable (the arm fails it;
# tune says so with exit 3): docs/design.md, "Any arm". Run against config/payload_arm/plant_sim.yaml:
#   ros2 run flexlink_control fo_smc --ros-args --params-file config/payload_arm/fo_smc.yaml
fo_smc:
  ros__parameters:
    model:
      source: physics
      omega: [20.53, 55.88, 101.36, 177.66, 286.84]
      phi_prime_0: [32.8184, 10.4096, 6.1588, 3.8529, 2.4422]
      phi_tip: [0.3214, -1.6407, 2.4586, -2.301, 2.1568]
      J: 0.0
      rho: 1.0
      length: 1.0
      EI: 1.0
      J0: 0.1
      m_p: 0.1
      J_p: 0.005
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
      N: [-11.841295597905763, 0.0, 0.0, 0.0, 0.0, 0.0, -26.738240275858484, 0.0, 0.0, 0.0, 0.0, 0.0, -18.094406257502527,
        0.0, 0.0, 0.0, 0.0, 0.0, -11.200873904803707, 0.0, 0.0, 0.0, 0.0, 0.0, -8.158591978696439]
      L: [0.06168889838754771, -0.22894897134265435, 0.1141608240147303, 0.9669875595794051, 0.025339899186650885, -0.3834140346812728,
        0.01936933876643418, -0.1249752982021714, 0.14228991916892875, -0.3975793219930603]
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
