# The true arm of fo_smc.yaml beside it (the physical link, config/physical/, with the arm's
# tip mass, friction and encoder), at rest at 0.
plant_sim:
  ros__parameters:
    rate_hz: 1000.0
    timing: realtime
    model:
      source: physics
      omega:
      - 20.53
      - 55.88
      - 101.36
      - 177.66
      - 286.84
      phi_prime_0:
      - 32.8184
      - 10.4096
      - 6.1588
      - 3.8529
      - 2.4422
      phi_tip:
      - 0.3214
      - -1.6407
      - 2.4586
      - -2.301
      - 2.1568
      J: 0.0
      rho: 0.5
      length: 1.0
      EI: 1.0
      J0: 0.002
      m_p: 0.02
      J_p: 0.0
      zeta: 0.05
      modes: 5
    initial_state:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    u_max: 0.5
    noise_std:
    - 0.0
    - 0.0
    quantization:
    - 0.0005
    - 0.0005
    disturbance: 0.0
    disturbance_amplitude: 0.0
    disturbance_frequency: 0.0
    friction:
      coulomb: 0.006
      viscous: 0.0
      stiction: 0.009
    delay: 0.0
    substeps: 20
    seed: 0
    duration: 0.0
    joints:
      hub: hub
      tip: tip
