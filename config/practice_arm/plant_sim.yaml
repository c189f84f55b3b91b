# plant_sim as an arm the package was never designed for: practise the identification path of
# docs/your-arm.md on it (excite -> record -> identify -> tune -> design -> run), then do the same
# on your own arm. Physical parameters unlike the paper's: a heavier hub, a payload, another
# stiffness. Use it on top of the shipped file:
#   ros2 run flexlink_control plant_sim --ros-args --params-file config/plant_sim.yaml \
#     --params-file config/practice_arm/plant_sim.yaml
# Its modes (computed from the physics, 5 simulated): 3.867, 9.057, 20.42, 39.36, 65.26 Hz;
# J = 0.2449 kg m^2.
plant_sim:
  ros__parameters:
    model:
      source: physics
      rho: 0.8                 # [kg/m]
      length: 0.9              # [m]
      EI: 2.5                  # [N m^2]
      J0: 0.01                 # hub [kg m^2]
      m_p: 0.05                # payload [kg]
      J_p: 0.0
      zeta: 0.02
      modes: 5
    initial_state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    noise_std: [1.0e-5, 1.0e-5]  # encoder-like sensor noise [rad]
