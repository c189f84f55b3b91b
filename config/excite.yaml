# excite: the excitation for identification (ROS 2 parameters file).
#   ros2 run flexlink_control excite --ros-args --params-file config/excite.yaml
#   flexlink record --out my_arm/bag          (meanwhile, in another shell)
#   flexlink identify my_arm/bag --modes 3 --length 1.0 --out my_arm/model.yaml --configs my_arm
# A collocated PD holds the hub where it starts (passive: stable on any arm) while a logarithmic
# chirp sweeps 0.2..100 Hz for 20 s; then 2 s of holding, the safe torque, and exit 0.
# docs/your-arm.md walks through the whole path.
excite:
  ros__parameters:
    rate_hz: 1000.0
    control:
      u_max: 0.5               # the torque limit; the test torque's peak must stay below it
    excite:
      kp: 1.0                  # PD about the set angle [N m/rad]: stiff enough to hold the arm,
      kd: 0.2                  # soft enough to leave the modes visible [N m s/rad]
      derivative_cutoff_hz: 50.0
      set_angle: 0.0           # [rad], about the first measured hub angle (relative: true)
      relative: true
      waveform: chirp          # chirp | multisine
      f_low: 0.2               # [Hz] below the lowest mode you expect
      f_high: 100.0            # [Hz] above the highest mode you want to identify
      amplitude: 0.3           # peak test torque [N m]
      duration: 20.0           # [s] at least 5 periods of the lowest mode
      hold_before: 1.0         # [s]
      hold_after: 2.0          # [s]
      lines: 200               # multisine only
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
