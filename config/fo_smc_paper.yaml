# fo_smc with the paper's method only (ROS 2 parameters file): the observer estimates F x, as in
# the paper, and no disturbance; a constant torque disturbance then leaves a steady tip offset
# (0.109 rad per N m). The shipped default (config/fo_smc.yaml) adds the disturbance estimate.
#   ros2 run flexlink_control fo_smc --ros-args --params-file config/fo_smc_paper.yaml
#   flexlink design config/fo_smc_paper.yaml
# The sliding surface is the paper's (Table 2); the order-4 observer's free parameters N
# (continuous-time poles, so that the design holds at any rate_hz) and L were found by the
# two-stage search of docs/design.md. G, D, H and T are solved exactly from N and L on loading.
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
      time_domain: continuous    # N below is Hurwitz (1/s); the observer runs discretised at rate_hz
      order: 4
      disturbance: false        # the paper: the observer estimates F x only
      N: [-83.66801552646811, 0.0, 0.0, 0.0, 0.0, -18.39770965787501, 0.0, 0.0, 0.0, 0.0, -13.491130108623912, 0.0, 0.0, 0.0, 0.0, -65.95057702289954]   # continuous-time, 1/s: discretised by ZOH at rate_hz
      L: [0.1658026047142762, 4.5681982543766555, -0.008198579113557437, 0.4616359550816177, 0.03240303501286959, -1.4647472522243912, 0.08204772936110732, 4.521490636792222]
    verify:
      truth_modes: 5
      require_truth_stable: true
      require_delay_stable: true   # also with the command one period late (transport delay)
    control:
      u_max: 0.5
      boundary_layer: 0.0
      rate_limit: 0.0
    reference:
      mode: regulation         # regulation | tracking | step | ramp | topic
      target: 0.7853981633974483
    joints:
      hub: hub
      tip: tip
      command: [hub]
