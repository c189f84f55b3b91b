"""flexlink_sim: the embedded plant simulator (numerical core in plant.py, ROS node in node.py)."""

import flexlink_control  # noqa: F401  (sets single-threaded BLAS before numpy loads)
