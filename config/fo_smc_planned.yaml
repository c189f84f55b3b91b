# fo_smc for planned minimum-time moves on the paper's arm (Table 1): reference.mode planned
# (a move per goal on ~/goal, or the move of reference.plan_file from `flexlink plan`), the
# shipped surface (paper Table 2) and an observer re-tuned for the planned reference: the loop's
# spectral radius on the truths with every frequency x 0.9..1.1 held below 0.993 instead of
# 0.997, so that what the plan leaves on an arm whose frequencies are off decays faster
# (docs/design.md, "Planned minimum-time moves"). Costs torque noise: 0.124 N m std at 1 mrad
# sensor noise against the shipped design's 0.043. N and L:
#   flexlink tune config/fo_smc.yaml --restarts 2 --start-from-config --noise-weight 0.3 \
#       --rho-max 0.993
#   ros2 run flexlink_control fo_smc --ros-args --params-file config/fo_smc_planned.yaml
#   flexlink design config/fo_smc_planned.yaml
fo_smc:
  ros__parameters:
    rate_hz: 1000.0
    model:
      source: table            # the paper's Table 1 (see docs/paper.md for why not 'physics')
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
      mode: given
      gamma: [6.3461, 1.8134, 4.1048, 0.8301, -0.0635, -0.1765]
      k1: 67.71
      k2: 0.001
    observer:
      time_domain: continuous    # N below is Hurwitz (1/s); discretised at rate_hz
      order: 5                   # 2 n + 2 states + d, minus 2 outputs
      disturbance: true          # estimate and cancel a constant input disturbance
      N: [-61.85214593416179, 0.0, 0.0, 0.0, 0.0, 0.0, -15.492004949561434, 0.0, 0.0, 0.0, 0.0, 0.0, -12.10186448909861, 0.0, 0.0, 0.0, 0.0, 0.0, -51.4283631839502, 0.0, 0.0, 0.0, 0.0, 0.0, -9.346376228373114]
      L: [0.1377592374516825, 5.111451145818081, -0.011410532605545738, 1.2159211102974363, 0.007323194513732331, -0.6937875789176441, 0.028068104345310305, 1.7992454828997104, -0.0025904774008920673, 0.23973306811397727]
    verify:
      truth_modes: 5
      require_truth_stable: true
      require_delay_stable: true   # also with the command one period late (transport delay)
    control:
      u_max: 0.5
      boundary_layer: 0.0
      rate_limit: 0.0
    reference:
      mode: planned            # a move per goal on ~/goal, or reference.plan_file's (docs/design.md)
      target: 0.7853981633974483
    joints:
      hub: hub
      tip: tip
      command: [hub]
    measurement:
      # the node whose /joint_states are the arm's: on hardware, your driver (for example
      # joint_state_broadcaster); empty: refuse to guess between several publishers
      source_node: plant_sim
