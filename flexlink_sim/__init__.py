"""flexlink_sim: the embedded plant simulator (numerical core in plant.py, ROS node in node.py)."""
