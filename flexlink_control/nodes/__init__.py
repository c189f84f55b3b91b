"""The ROS 2 nodes of the package (fo_smc) and the helpers they share."""
