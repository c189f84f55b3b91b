# excite: the friction experiment (ROS 2 parameters file), after the excitation.
#   ros2 run flexlink_control excite --ros-args --params-file config/excite_friction.yaml
#   flexlink record --out my_arm/friction_bag    (meanwhile, in another shell)
#   flexlink identify my_arm/bag --modes 3 --length 1.0 --out my_arm/model.yaml \
#       --configs my_arm --friction my_arm/friction_bag
# Four breakaway searches (a slow torque ramp from rest each way, twice; the torque off in
# between), then cruises each way at 0.08, 0.16 and 0.24 rad/s (a PD on the hub along a ramp):
# about 60-90 s, and the hub sweeps 0.96 rad each way at the fastest speed: give the arm that
# room (or lower friction_speeds / friction_cruise_time). The hub friction's Coulomb, viscous
# and breakaway torques come out with their standard errors (docs/your-arm.md).
excite:
  ros__parameters:
    rate_hz: 1000.0
    control:
      u_max: 0.5
    excite:
      waveform: friction
      friction_speeds: [0.08, 0.16, 0.24]   # [rad/s], each way
      friction_cruise_time: 3.0  # [s] at each speed
      friction_accel_time: 1.0   # [s] to reach it and to leave it (raised cosine)
      friction_settle: 1.5       # [s] of holding before each step
      friction_kp: 3.0           # the cruises' PD [N m/rad] ...
      friction_kd: 1.0           # ... [N m s/rad]
      friction_cutoff_hz: 5.0    # its rate filter: an encoder's steps make the rate noisy
      friction_repeats: 2        # breakaway searches each way
      breakaway_rate: 0.003      # [N m/s]: slower is closer
      breakaway_motion: 0.0002   # [rad] the ramp's way: the hub's first encoder step
      breakaway_quiet: 1.0       # [s] the hub still before a ramp starts
      breakaway_max: 0.1         # [N m] a search gives up here
      hold_after: 2.0            # [s]
    joints:
      hub: hub
      tip: tip
      command: [hub]
    safety:
      watchdog_periods: 10
      safe_torque: 0.0
      max_jump: 0.5
      tip_limits: [-3.141592653589793, 3.141592653589793]
      hub_limits: [-1000.0, 1000.0]
