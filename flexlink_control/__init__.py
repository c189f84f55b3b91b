"""flexlink_control: functional-observer based sliding mode control of a flexible link.

The numerical core (``model``, ``design``, ``controller``, ``reference``,
``config``) does not import ROS; the nodes in ``flexlink_control.nodes`` are
thin shells around it.
"""
__version__ = "0.1.0"
