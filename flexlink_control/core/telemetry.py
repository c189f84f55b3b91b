"""The controllers' ``~/signals``: several samples per message, every sample kept.

A controller publishes its internal signals (sigma, the functional estimates, the command, the
reference) for every sample it steps; one message per sample cost the loop a publish and every
recorder a take per sample. A batch of ``batch`` samples goes out as one
``std_msgs/Float64MultiArray`` (at 100 Hz for 10 samples at 1 kHz), laid out as a row-major
``samples x columns`` matrix described by its ``layout``:

* ``layout.dim[0]``: label ``samples``, size n (the rows in this message), stride ``n * ncols``;
* ``layout.dim[1]``: label ``stamp_sec,stamp_nanosec,<signal names>`` (comma-separated), size
  ``ncols``, stride ``ncols``;
* ``data``: row after row; each row is the measurement's stamp (seconds and nanoseconds as
  exact doubles) followed by the signals.

Foxglove and PlotJuggler plot ``data[i]`` of such a message; :func:`unpack` (used by
``flexlink report``, identification and plant_sim's beam markers) turns a message back into
per-sample rows. No ROS import here: the message class is passed in.
"""

from __future__ import annotations

import array
from types import SimpleNamespace

__all__ = ["SignalBatcher", "unpack", "is_batch", "STAMP_COLUMNS"]

#: The first two columns of a row: the measurement's stamp.
STAMP_COLUMNS = ("stamp_sec", "stamp_nanosec")


class SignalBatcher:
    """Rows of signals collected into one message every ``batch`` samples.

    Parameters
    ----------
    names : list of str
        The signals' names (the columns after the stamp).
    batch : int
        Samples per message (1: one message per sample).
    msg_type : type
        ``std_msgs.msg.Float64MultiArray`` (passed in: the core imports no ROS).
    dim_type : type
        ``std_msgs.msg.MultiArrayDimension``.
    """

    def __init__(self, names, batch: int, msg_type, dim_type) -> None:
        if batch < 1:
            raise ValueError(f"batch must be at least 1 sample; got {batch}")
        self.names = list(names)
        self.ncols = len(STAMP_COLUMNS) + len(self.names)
        self.batch = int(batch)
        self._msg_type, self._dim_type = msg_type, dim_type
        self._label = ",".join(STAMP_COLUMNS + tuple(self.names))
        self._rows = array.array("d")
        self.n = 0

    def add(self, sec: int, nanosec: int, values) -> bool:
        """One sample's row; True when the batch is full (:meth:`message` then empties it).

        Parameters
        ----------
        sec, nanosec : int
            The measurement's stamp.
        values : sequence of float
            The signals, in the order of ``names``.
        """
        r = self._rows
        r.append(sec)
        r.append(nanosec)
        r.extend(values)
        self.n += 1
        return self.n >= self.batch

    def message(self):
        """The rows so far as one message (None when there are none); empties the batch."""
        if self.n == 0:
            return None
        m = self._msg_type()
        d0, d1 = self._dim_type(), self._dim_type()
        d0.label, d0.size, d0.stride = "samples", self.n, self.n * self.ncols
        d1.label, d1.size, d1.stride = self._label, self.ncols, self.ncols
        m.layout.dim = [d0, d1]
        m.data = self._rows
        self._rows = array.array("d")
        self.n = 0
        return m


def is_batch(msg) -> bool:
    """Whether ``msg`` is a batch in this layout (a Float64MultiArray whose second dimension's
    label starts with the stamp's columns).

    Parameters
    ----------
    msg : message
        Any deserialised message.
    """
    layout = getattr(msg, "layout", None)
    if layout is None or len(layout.dim) != 2:
        return False
    return str(layout.dim[1].label).startswith(",".join(STAMP_COLUMNS))


def unpack(msg) -> list:
    """Per-sample rows of a signals message: objects with ``header.stamp.sec`` /
    ``header.stamp.nanosec``, ``name`` and ``position`` (as a per-sample ``JointState`` of the
    signals has), oldest first. A ``JointState`` (one sample per message) is returned as it is.

    Parameters
    ----------
    msg : message
        A deserialised ``Float64MultiArray`` in the layout above, or a ``JointState``.
    """
    if hasattr(msg, "position"):
        return [msg]
    dims = list(msg.layout.dim)
    if len(dims) != 2:
        raise ValueError(f"a signals batch has 2 layout dimensions; this one has {len(dims)}")
    cols = str(dims[1].label).split(",")
    if tuple(cols[:2]) != STAMP_COLUMNS:
        raise ValueError(f"a signals batch's columns start with the stamp; got {cols[:2]}")
    ncols, n = int(dims[1].size), int(dims[0].size)
    data = list(msg.data)
    if ncols != len(cols) or len(data) < n * ncols:
        raise ValueError(
            f"a signals batch of {n} x {ncols} values holds {len(data)} ({len(cols)} labels)"
        )
    names = cols[2:]
    out = []
    for i in range(n):
        row = data[i * ncols : (i + 1) * ncols]
        stamp = SimpleNamespace(sec=int(row[0]), nanosec=int(row[1]))
        out.append(
            SimpleNamespace(header=SimpleNamespace(stamp=stamp), name=names, position=row[2:])
        )
    return out
