# fo_smc for the paper's arm (Table 1) with a strain gauge at the root as the tip channel
# (joints.tip_signal: root_strain): the observer is designed for [theta_c, strain] (the strain
# row of flexlink_control.model.root_strain_row, calibrated so that the first mode reads as its
# deflection). 3 design modes (a root gauge weighs mode i by omega_i^2 phi_i'(0): per unit of tip
# deflection, mode 2 reads 6.3 times, mode 3 40 times, mode 5 1654 times stronger than mode 1),
# observer order 7, surface.mode auto. N and L: `flexlink tune` with its defaults (2 min 50 s).
# Measured (test_sensors.py, from rest at pi/8): regulation within 1 mrad in 1.155 s against a
# 3-mode truth (the tip-angle design config/fo_smc.yaml: 1.105 s), 2.403 s against the 5-mode
# truth (1.106 s): the strain of the modes the design does not model is observation spillover.
#   flexlink design config/paper_root_strain/fo_smc.yaml
fo_smc:
  ros__parameters:
    model:
      source: table
      omega: [20.53, 55.88, 101.36, 177.66, 286.84]
      phi_prime_0: [32.8184, 10.4096, 6.1588, 3.8529, 2.4422]
      phi_tip: [0.3214, -1.6407, 2.4586, -2.301, 2.1568]
      J: 0.0
      rho: 0.5
      length: 1.0
      EI: 1.0
      J0: 0.002
      m_p: 0.0
      J_p: 0.0
      zeta: 0.05
      design_modes: 3
    actuator: {type: torque, resistance: 0.0, torque_constant: 0.0, back_emf_constant: 0.0, gear_ratio: 1.0, motor_efficiency: 1.0,
      gear_efficiency: 1.0, current_limit: 0.0, viscous: 0.0}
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
      order: 7
      disturbance: true
      N: [-4.55073061524688, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3.9150296483049907, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -237.06514490393465,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -5.061679508930641, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3.6897850598524915, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -11.285296926925877, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -134.19135757210023]
      L: [0.2110846830751442, -0.3173856201878617, 0.8571328732625275, -0.49089379820899237, -0.22556734717904625, 0.42156076657817304,
        0.018511358954157984, 0.49757876341869545, 0.09826644514032076, -0.10849281169965795, -0.18649731594156627, -0.23528036187556917,
        -0.08867631010808504, 0.25685360194050233]
      G: []
      D: []
      H: []
      T: []
    verify: {truth_modes: 5, require_truth_stable: true, require_delay_stable: true, require_friction_stable: false}
    control: {u_max: 0.5, boundary_layer: 0.0, rate_limit: 0.0, delay_periods: -1}
    reference: {mode: regulation, target: 0.7853981633974483, initial: 0.0, step_time: 0.0, rate: 0.5, feedforward: rigid,
      plan_file: '', plan_margin: 0.2}
    joints:
      hub: hub
      tip: tip
      tip_signal: root_strain
      command: [hub]
