# Issue 43's first arm as docs/your-arm.md's chain made it (bench/bench_chain.py --tune, seed 3):
# the physical link with a 0.02 kg tip mass, hub Coulomb friction 0.006 N m and stiction 0.009, a
# 0.5 mrad encoder on both angles; excited, identified (--modes 3, its fourth mode kept above), the
# friction experiment, tuned (170 s); the regulation 0 -> pi/8. monitor.hub_friction as
# flexlink identify --configs now writes it (the breakaway, the dither and the compensation).
fo_smc:
  ros__parameters:
    model:
      source: table
      omega:
      - 19.308375337539218
      - 53.62963368035326
      - 97.15435450747646
      - 169.81920175856456
      phi_prime_0:
      - 7.43575175793347
      - 14.299145979539205
      - 12.721365760547132
      - 7.742253676763371
      phi_tip:
      - -2.3157548115906814
      - 1.809073981802883
      - -1.8114091622380093
      - 1.7376924644313387
      J: 0.18876854417294014
      rho: 0.5
      length: 1.0
      EI: 1.0
      J0: 0.002
      m_p: 0.0
      J_p: 0.0
      zeta:
      - 0.04874451010135497
      - 0.048292946183603136
      - 0.051473589759502295
      - 0.06648411817112915
      design_modes: 2
    actuator:
      type: torque
      resistance: 0.0
      torque_constant: 0.0
      back_emf_constant: 0.0
      gear_ratio: 1.0
      motor_efficiency: 1.0
      gear_efficiency: 1.0
      current_limit: 0.0
      viscous: 0.0
    rate_hz: 1000.0
    surface:
      mode: auto
      auto_speed: 4.0
      auto_move: 0.39269908169872414
      gamma:
      - 6.3461
      - 1.8134
      - 4.1048
      - 0.8301
      - -0.0635
      - -0.1765
      poles_real:
      - -10.0
      - -20.0
      - -20.0
      - -40.0
      - -40.0
      poles_imag:
      - 0.0
      - 20.0
      - -20.0
      - 50.0
      - -50.0
      k1: 67.71
      k2: 0.001
    observer:
      time_domain: continuous
      order: 5
      disturbance: true
      N:
      - -40.57487102421649
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - -7.24015579132756
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - -5.404367600956309
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - -77.99565188611594
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - -8.286959015912496
      L:
      - 0.09575016808831774
      - 0.6350994166965265
      - -0.005265502586934314
      - 1.3096240401139199
      - 0.009345427564001025
      - -0.27492731744552146
      - 0.19037432563996134
      - 0.9029611858753199
      - 0.0037870267521598637
      - 0.53186451304587
      G: []
      D: []
      H: []
      T: []
    verify:
      truth_modes: 4
      require_truth_stable: true
      require_delay_stable: true
      require_friction_stable: false
      sensor_noise:
      - 0.00014707522034395194
      - 0.00014433756729739057
    control:
      u_max: 0.5
      boundary_layer: 0.0
      rate_limit: 0.0
      dither_amplitude: 0.0181
      dither_frequency: 100.0
      friction_compensation: 0.005969
      delay_periods: -1
    reference:
      mode: regulation
      target: 0.39269908169872414
      initial: 0.0
      step_time: 0.0
      rate: 0.5
      feedforward: quasi_static
      plan_file: ''
      replan: false
      replan_identify: 0.2
      replan_handover: 0.3
      plan_margin: 0.2
    joints:
      hub: hub
      tip: tip
      tip_signal: angle
      command:
      - hub
    monitor:
      hub_friction: 0.0331
