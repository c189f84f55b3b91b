# fo_smc: FO-SMC controller parameters (ROS 2 parameters file).
#   ros2 run flexlink_control fo_smc --ros-args --params-file config/fo_smc.yaml
#   flexlink design config/fo_smc.yaml
# The sliding surface is the paper's (Table 2); the order-4 discrete observer's free
# parameters N and L were found by the two-stage search of docs/design.md. G, D, H and T
# are not stored: they are solved exactly from N and L when the design loads.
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
      time_domain: discrete
      order: 4
      N: [0.9317203036603118, 0.0, 0.0, 0.0, 0.0, 0.9743524048056725, 0.0, 0.0, 0.0, 0.0, 0.9874547033655758, 0.0, 0.0, 0.0, 0.0, 0.9443943658224304]
      L: [0.1664207111008462, 2.086470010684948, -0.06162229302919989, 8.283941317508585, 0.06619639452189381, -2.452425164924172, 0.1421772058271489, 2.8603604594166803]
    verify:
      truth_modes: 5
      require_truth_stable: true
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
