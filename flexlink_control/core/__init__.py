"""The core: the arm's model, the FO-SMC design and its checks, the control law and its guards,
the parameters and their schema. No ROS, no plant, no plotting (test_architecture.py).
"""
