# plant_sim for config/paper_root_strain/fo_smc.yaml: the paper's arm (config/plant_sim.yaml)
# with a root strain gauge as the tip channel (ground_truth keeps the tip angle).
plant_sim:
  ros__parameters:
    rate_hz: 1000.0
    timing: realtime           # realtime | lockstep
    model:
      source: table
      omega: [20.53, 55.88, 101.36, 177.66, 286.84]
      phi_prime_0: [32.8184, 10.4096, 6.1588, 3.8529, 2.4422]
      phi_tip: [0.3214, -1.6407, 2.4586, -2.3010, 2.1568]
      J: 0.0
      rho: 0.5
      length: 1.0
      EI: 1.0
      J0: 0.002
      m_p: 0.0
      J_p: 0.0
      zeta: 0.05
      modes: 5
    initial_state: [0.39269908169872414, 0.001, 0.002, 0.002, 0.002, 0.001, 0.0, 0.0001, 0.0002, 0.0002, 0.0003, 0.0002]
    u_max: 0.5
    noise_std: [0.0, 0.0]
    quantization: [0.0, 0.0]   # encoder resolution of theta_c, theta_t [rad]
    tip_signal: root_strain
    disturbance: 0.0           # d0 + a sin(2 pi f t) on the hub [N m]
    disturbance_amplitude: 0.0
    disturbance_frequency: 0.0 # [Hz]
    friction:                  # on the hub: viscous w + coulomb sgn(w), breakaway stiction
      coulomb: 0.0
      viscous: 0.0
      stiction: 0.0
    delay: 0.0                 # input delay [samples] (offline and lockstep)
    substeps: 20               # per period, for Coulomb friction and delays
    seed: 0
    duration: 0.0              # 0: run until stopped
    joints:
      hub: hub
      tip: tip
