# fo_smc for the paper's link from its physical parameters (ROS 2 parameters file): a physically
# consistent arm (the modes solved from rho, l, EI, J0; docs/paper.md), unlike Table 1.
#   ros2 run flexlink_control fo_smc --ros-args --params-file config/physical/fo_smc.yaml
#   flexlink design config/physical/fo_smc.yaml
# The sliding surface is chosen from the arm (surface.mode: auto, docs/design.md); the observer
# estimates a constant disturbance as the default does. N and L: `flexlink tune
# config/physical/fo_smc.yaml --restarts 2 --start-from-config --noise-weight 0.3
# --friction-weight 50` (5.7 min here; docs/design.md, "Any arm").
fo_smc:
  ros__parameters:
    rate_hz: 1000.0
    model:
      source: physics          # modes from the paper's physical parameters (docs/paper.md)
      omega: [20.53, 55.88, 101.36, 177.66, 286.84]
      phi_prime_0: [32.8184, 10.4096, 6.1588, 3.8529, 2.4422]
      phi_tip: [0.3214, -1.6407, 2.4586, -2.3010, 2.1568]
      J: 0.0                   # 0: J0 + rho l^3/3 + J_p + m_p l^2 = 0.168667
      rho: 0.5
      length: 1.0
      EI: 1.0
      J0: 0.002
      m_p: 0.0
      J_p: 0.0
      zeta: 0.05
      design_modes: 2
    surface:
      mode: auto               # the optimal sliding surface of this arm (docs/design.md)
      auto_speed: 4.0
      auto_move: 0.39269908169872414
      gamma: [6.3461, 1.8134, 4.1048, 0.8301, -0.0635, -0.1765]
      k1: 67.71
      k2: 0.001
    observer:
      time_domain: continuous    # N below is Hurwitz (1/s); discretised at rate_hz
      order: 5                   # 2 n + 2 states + d, minus 2 outputs
      disturbance: true          # estimate and cancel a constant input disturbance
      N: [-12.513613701980077, 0.0, 0.0, 0.0, 0.0, 0.0, -6.795406937672043, 0.0, 0.0, 0.0, 0.0, 0.0, -6.713368799890052, 0.0, 0.0, 0.0, 0.0, 0.0, -7.119885983405977, 0.0, 0.0, 0.0, 0.0, 0.0, -16.795717238573125]
      L: [1.155768773831079, 5.190707922211827, 2.838930625699131, -2.0514781446346424, -3.9596000628427754, -1.9104871011658453, 0.14213478721543257, -6.707606251237161, -0.9284367238502511, -2.928719711346793]
    verify:
      truth_modes: 5
      require_truth_stable: true
      require_delay_stable: true   # also with the command one period late (transport delay)
      require_friction_stable: true  # and with every viscous hub damping (no friction hunting)
    control:
      u_max: 0.5
      boundary_layer: 0.0
      rate_limit: 0.0
    reference:
      mode: regulation         # regulation | tracking | step | ramp | topic
      target: 0.7853981633974483
      feedforward: quasi_static  # x_d with the modes' deflection under J theta_d'' (tracking 2.33 s, not 8.06 s)
    joints:
      hub: hub
      tip: tip
      command: [hub]
    measurement:
      # the node whose /joint_states are the arm's: on hardware, your driver (for example
      # joint_state_broadcaster); empty: refuse to guess between several publishers
      source_node: plant_sim
