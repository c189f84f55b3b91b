"""flexlink_control: functional-observer based sliding mode control of a flexible link.

The numerical core (``model``, ``design``, ``controller``, ``reference``,
``assembly``, ``simulate``) does not import ROS; the nodes in
``flexlink_control.nodes`` and ``flexlink_sim.node`` are thin shells around it.
"""

import os as _os

# Every matrix here is at most a few dozen rows: BLAS threads only add
# wake-up latency and, on a loaded 2-core machine, spin against the control
# loop. Set before numpy is first imported; an explicit user setting wins.
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_v, "1")

__version__ = "0.1.0"
