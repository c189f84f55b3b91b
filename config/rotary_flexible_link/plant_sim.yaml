# plant_sim for the Quanser Rotary Flexible Link on an SRV02 servo (high gear): a voltage-driven
# geared DC motor, the servo angle from its encoder and the link's deflection alpha from the strain
# gauge. The values and their sources are in config/rotary_flexible_link/fo_smc.yaml.
#   ros2 run flexlink_control plant_sim --ros-args --params-file config/rotary_flexible_link/plant_sim.yaml
plant_sim:
  ros__parameters:
    rate_hz: 1000.0
    command_topic: /voltage_controller/commands  # a forward command controller on the servo's voltage interface
    timing: realtime           # realtime | lockstep
    model:
      source: physics
      rho: 0.17060367454068243 # 0.065 kg / 0.381 m
      length: 0.381
      EI: 0.10332110092963821
      J0: 0.00208467280625
      m_p: 0.0
      J_p: 0.0
      zeta: 0.03
      modes: 5
    actuator:
      type: dc_motor
      resistance: 2.6
      torque_constant: 0.00768
      back_emf_constant: 0.00768
      gear_ratio: 70.0
      motor_efficiency: 0.69
      gear_efficiency: 0.9
      current_limit: 0.0       # the UPM-2405 limits at 5 A, above 10 V / 2.6 Ohm = 3.85 A
      viscous: 0.015           # B_eq, high gear (SRV02 User Manual, Table 3.1)
    initial_state: [0.0]
    u_max: 10.0                # V: the data-acquisition card's +-10 V output
    noise_std: [0.0, 0.0001]   # the strain gauge: 0.1 mrad (no figure in the manuals)
    quantization: [0.0015339807878856412, 0.0]  # SRV02-E encoder, 4096 counts/rev
    tip_signal: deflection     # the tip joint carries alpha = theta_t - theta_c
    disturbance: 0.0
    disturbance_amplitude: 0.0
    disturbance_frequency: 0.0
    friction:
      coulomb: 0.0
      viscous: 0.0             # beyond the servo's B_eq (actuator.viscous)
      stiction: 0.0
    delay: 0.0
    substeps: 20
    seed: 0
    duration: 0.0
    joints:
      hub: servo
      tip: deflection
