# fo_smc for config/practice_arm/plant_sim.yaml, made by the path of docs/your-arm.md from a real-time
# recording (excite + plant_sim + flexlink record): flexlink identify BAG --modes 3 --length 0.9
# --configs DIR --uniform, then flexlink tune DIR/fo_smc.yaml --noise-weight 0.3 (2 min 51 s). The
# model below is the identified one (table source, 3 modes, zeta per mode).
fo_smc:
  ros__parameters:
    model:
      source: table
      omega: [24.296925848633244, 56.90895387732149, 128.32449549863807]
      phi_prime_0: [6.363421868065402, 6.646210800072666, 2.8273776531152315]
      phi_tip: [-1.5464416410608186, 1.3475795336192142, -1.3927669395919229]
      J: 0.244864506969478
      rho: 0.5
      length: 0.9
      EI: 1.0
      J0: 0.002
      m_p: 0.0
      J_p: 0.0
      zeta: [0.020000131562087093, 0.020000312769666486, 0.020007821684696985]
      design_modes: 2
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
      order: 5
      disturbance: true
      N: [-24.23351416907549, 0.0, 0.0, 0.0, 0.0, 0.0, -17.442291479550274, 0.0, 0.0, 0.0, 0.0, 0.0, -43.570273694744756,
        0.0, 0.0, 0.0, 0.0, 0.0, -31.317023854976007, 0.0, 0.0, 0.0, 0.0, 0.0, -10.964621537295379]
      L: [3.784650612072054e-05, 0.9003833645429007, -0.18318922680408906, 0.041338746079383884, 0.37118179774176263, 0.07380945020195899,
        -0.3204658304031204, -0.189350116781313, -0.04882445925633523, -0.45469025622032244]
      G: []
      D: []
      H: []
      T: []
    verify: {truth_modes: 3, require_truth_stable: true, require_delay_stable: true, require_friction_stable: false}
    control: {u_max: 0.5, boundary_layer: 0.0, rate_limit: 0.0}
    reference: {mode: regulation, target: 0.7853981633974483, initial: 0.0, step_time: 0.0, rate: 0.5,
      feedforward: quasi_static}  # the modes' deflection in x_d (tracking; docs/design.md)
    joints:
      hub: hub
      tip: tip
      command: [hub]
    measurement:
      # the node whose /joint_states are the arm's: on hardware, your driver (for example
      # joint_state_broadcaster); empty: refuse to guess between several publishers
      source_node: plant_sim
