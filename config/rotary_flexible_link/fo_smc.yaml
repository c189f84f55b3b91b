# fo_smc for the Quanser Rotary Flexible Link on an SRV02 rotary servo (high gear): the command
# is the motor voltage, the hub angle is the servo's encoder and the tip joint carries the strain
# gauge's deflection alpha = theta_t - theta_c (calibrated to an angle, the Quanser convention).
#   ros2 run flexlink_control fo_smc --ros-args --params-file config/rotary_flexible_link/fo_smc.yaml
#   flexlink design config/rotary_flexible_link/fo_smc.yaml
#
# Sources (public):
#   [M] SRV02 User Manual v1.0, Quanser: Table 3.1 (R_m 2.6 Ohm, k_t = k_m 7.68e-3, K_g 70 high
#       gear, eta_m 0.69, eta_g 0.90, J_m,rotor 3.90e-7, J_tach 7.06e-8 kg m^2, B_eq 0.015 N m s/rad
#       high gear, at most 1 A and 50 Hz of input), Table 3.2 (gear masses and radii), Table 3.3
#       (encoder 4096 counts/rev).
#   [Q] Quanser's setup scripts for the experiment (config_flexgage_exp.m: link 15 in = 0.381 m,
#       65 g, natural frequency 3 Hz "experimentally determined"; Calc_SRV02_Parameters: the
#       high-gear J_eq = J_24 + 2 J_72 + J_120 + K_g^2 (J_m,rotor + J_tach) eta_g; VMAX_DAC 10 V).
# Conversions:
#   rho = 0.065 kg / 0.381 m. J0 = J_eq = 2.0847e-3 kg m^2 from [Q]'s formula with [M]'s values.
#   EI: [Q] gives a lumped stiffness, K_stiff = (2 pi 3 Hz)^2 J_link, fitted to the link's
#   oscillation with the servo held; the same 3 Hz as the first clamped-free frequency of a
#   uniform beam, omega_1 = (1.8751)^2 sqrt(EI / (rho l^4)), gives EI = omega_1^2 rho l^4 / 1.8751^4
#   = 0.10332 N m^2 (test_rig.py checks it). With the hub free the first mode is then 4.65 Hz.
#   zeta 0.03: a free-oscillation test of the link in a public lab report measured 0.034.
#   The motor: tau = eta_g eta_m K_g k_t (V - K_g k_m theta_c') / R_m: 0.1284 N m per volt and a
#   back-EMF damping of 0.0690 N m s/rad, both in the design model (docs/your-arm.md).
#   B_eq is the servo's own damping (actuator.viscous), in the design model like the back-EMF.
#   The 1 A of [M] is the motor's continuous rating, not a limit the amplifier enforces.
# Observer N, L: `flexlink tune config/rotary_flexible_link/fo_smc.yaml --noise-weight 0.3`
# (2 min 50 s here): the encoder's 1.5 mrad steps and the gauge's noise are the arm's measurement
# noise; without a noise term the design passes 2.7 V per mrad of noise to the motor and the tip
# jitters by 1 mrad at rest (with it 0.1 V, 0.6 mrad). With verify.sensor_noise below, tune's
# default weighs that noise itself (0.101 V per mrad with no option; docs/design.md). Offline on plant_sim.yaml: 45 degrees
# within 1 mrad in 0.392 s (regulation), 0.196 s (planned: flexlink plan), bound 0.656 s.
fo_smc:
  ros__parameters:
    rate_hz: 1000.0
    command_topic: /voltage_controller/commands  # a forward command controller on the servo's voltage interface
    model:
      source: physics
      rho: 0.17060367454068243
      length: 0.381
      EI: 0.10332110092963821
      J0: 0.00208467280625
      m_p: 0.0
      J_p: 0.0
      zeta: 0.03
      design_modes: 2
    actuator:
      type: dc_motor
      resistance: 2.6
      torque_constant: 0.00768
      back_emf_constant: 0.00768
      gear_ratio: 70.0
      motor_efficiency: 0.69
      gear_efficiency: 0.9
      current_limit: 0.0
      viscous: 0.015           # B_eq, high gear (SRV02 User Manual, Table 3.1)
    surface:
      mode: auto
      auto_speed: 4.0
      auto_move: 0.7853981633974483
    observer:
      time_domain: continuous
      order: 5
      disturbance: true
      N: [-167.1038906694281, 0.0, 0.0, 0.0, 0.0, 0.0, -26.472838054024603, 0.0, 0.0, 0.0, 0.0, 0.0, -17.942608136084303, 0.0, 0.0, 0.0, 0.0, 0.0, -80.52223931197624, 0.0, 0.0, 0.0, 0.0, 0.0, -10.418634264181149]
      L: [-0.012114330590894253, 0.36621853244357044, -0.02016417587045971, 0.0843808607805255, 0.004881260755597168, -0.010716760198428247, -0.011984705623776548, 0.19953110225070755, 0.11162163294709296, -0.16561614834175642]
    verify:
      truth_modes: 5
      require_truth_stable: true
      require_delay_stable: true
      require_friction_stable: true
      sensor_noise: [0.00044282, 0.0001]  # the encoder's steps (1.534 mrad / sqrt 12) and the gauge's noise
    control:
      u_max: 10.0              # V
      boundary_layer: 0.0
      rate_limit: 0.0
    reference:
      mode: regulation
      target: 0.7853981633974483
      feedforward: quasi_static
    joints:
      hub: servo
      tip: deflection
      tip_signal: deflection
      command: [servo]
    measurement:
      source_node: plant_sim
    monitor:
      # the encoder's step is 1.53 mrad: a repeated count is only a frozen source beyond many
      # steps of predicted motion (the default 3 mrad stopped a healthy run while settling)
      freeze_motion: 0.01
      freeze_drift: 0.05
