# fo_smc for planned minimum-time moves on the paper's link from its physical parameters:
# reference.mode planned (a move per goal on ~/goal, or the move of reference.plan_file from
# `flexlink plan`), a faster optimal sliding surface (surface.auto_speed 7, k1 100; the shipped
# design's 4 and 67.71) and an observer re-tuned for it with the loop's spectral radius on the
# truths with every frequency x 0.9..1.1 held below 0.993 instead of 0.997 (docs/design.md,
# "Planned minimum-time moves"). Costs torque noise: 0.069 N m std at 1 mrad sensor noise
# against the shipped design's 0.044. N and L: `flexlink tune` of this file with the shipped
# N and L, surface.auto_speed 7 and surface.k1 100:
#   flexlink tune FILE --restarts 2 --start-from-config --noise-weight 0.3 \
#       --friction-weight 50 --rho-max 0.993
#   ros2 run flexlink_control fo_smc --ros-args --params-file config/physical/fo_smc_planned.yaml
#   flexlink design config/physical/fo_smc_planned.yaml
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
      auto_speed: 7.0
      auto_move: 0.39269908169872414
      gamma: [6.3461, 1.8134, 4.1048, 0.8301, -0.0635, -0.1765]
      k1: 100.0
      k2: 0.001
    observer:
      time_domain: continuous    # N below is Hurwitz (1/s); discretised at rate_hz
      order: 5                   # 2 n + 2 states + d, minus 2 outputs
      disturbance: true          # estimate and cancel a constant input disturbance
      N: [-11.745392118015971, 0.0, 0.0, 0.0, 0.0, 0.0, -6.602750263472553, 0.0, 0.0, 0.0, 0.0, 0.0, -6.564409439723788, 0.0, 0.0, 0.0, 0.0, 0.0, -6.655900764222931, 0.0, 0.0, 0.0, 0.0, 0.0, -45.89212997301108]
      L: [0.32824822699792006, 2.4416908770788086, 4.316045559173509, -4.016628814445533, -0.4135377393787632, -1.0787289124494919, -0.09251808519839022, -2.0938505608607088, -0.9001702271015111, -3.9818704700283725]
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
      mode: planned            # a move per goal on ~/goal, or reference.plan_file's (docs/design.md)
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
