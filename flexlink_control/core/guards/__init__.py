"""What stands between a control law and the arm, free of ROS: the safe loop (``safety``: the
measurement gate, the watchdog, the limits, the controlled stop), the consistency monitor
(``monitor``: does the arm answer the commands?) and its brake (``brake``), whether a driver
applies the commands (``confirm``), the lock on one
measurement source (``sourcelock``), the loop's hold (``holding``: are the answers in time?), the
loop watch (``loopwatch``: saturation, a limit cycle). Imports the laws' interface, the design,
the model and the base helpers.
"""
