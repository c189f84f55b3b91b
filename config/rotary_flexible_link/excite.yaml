# excite for the rotary flexible link (volts): the recording `flexlink identify ... --actuator
# dc_motor` needs (docs/your-arm.md, "A voltage-driven servo with a deflection sensor").
#   ros2 run flexlink_control excite --ros-args --params-file config/excite.yaml \
#       --params-file config/rotary_flexible_link/excite.yaml
# The PD holds the servo (5 V/rad, 0.2 V s/rad; the back-EMF adds its own damping) while a chirp
# of 3 V peak sweeps 0.2..60 Hz for 20 s (the first two modes at 4.65 and 19.2 Hz).
excite:
  ros__parameters:
    command_topic: /voltage_controller/commands  # a forward command controller on the servo's voltage interface
    control:
      u_max: 10.0              # V
    excite:
      kp: 5.0
      kd: 0.2
      f_high: 60.0
      amplitude: 3.0
    joints:
      hub: servo
      tip: deflection
      command: [servo]
