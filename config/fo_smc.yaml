# fo_smc: FO-SMC controller parameters (ROS 2 parameters file): the shipped default.
#   ros2 run flexlink_control fo_smc --ros-args --params-file config/fo_smc.yaml
#   flexlink design config/fo_smc.yaml
# The paper's sliding surface (Table 2) and an observer that also estimates a constant matched
# disturbance torque d (the design model augmented with d' = 0; observer of [F1 x - d; Gamma x],
# order 5), which the law cancels: a constant torque offset (amplifier offset, gravity on a
# tilted axis, cable drag) leaves no steady tip error. N (continuous-time poles, so that the design
# holds at any rate_hz) and L: `flexlink tune --start-from-config --noise-weight 0.3`
# (docs/design.md, "Disturbance rejection" and "Noise"): the robustness checks of the paper-only
# design (config/fo_smc_paper.yaml), seven times less torque noise (0.043 instead of 0.30 N m at
# 1 mrad sensor noise), regulation and tracking as fast. G, D, H and T are not stored: they are
# solved exactly from N and L when the design loads.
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
      N: [-70.05148305130905, 0.0, 0.0, 0.0, 0.0, 0.0, -15.463063173127368, 0.0, 0.0, 0.0, 0.0, 0.0, -14.447670331151379, 0.0, 0.0, 0.0, 0.0, 0.0, -54.30463394987243, 0.0, 0.0, 0.0, 0.0, 0.0, -6.160101731983624]
      L: [0.15441028171657067, 4.504799575248682, -0.01050000529189013, 1.5209786825063356, 0.006993660322464599, -1.002435244016805, 0.022851595057153982, 1.2960337476343051, 0.024859341046143766, 0.5530662326983048]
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
    measurement:
      # the node whose /joint_states are the arm's: on hardware, your driver (for example
      # joint_state_broadcaster); empty: refuse to guess between several publishers
      source_node: plant_sim
