"""rosbag2-compatible MCAP bags (ROS 2 Jazzy layout) written without rosbag2, and fast CDR.

- :mod:`rig_sim.bag.typesys`: our message types (from the .msg files) + the standard ones; schema texts.
- :mod:`rig_sim.bag.cdr`: CDR encode/decode of messages as dicts of numpy arrays.
- :mod:`rig_sim.bag.qos`: QoS profiles in rosbag2's format.
- :mod:`rig_sim.bag.writer`: :class:`BagWriter`.

The reader lives in :mod:`analysis.reader`.
"""

from rig_sim.bag.qos import LATCHED, STREAM, Qos
from rig_sim.bag.writer import BagExistsError, BagWriter

__all__ = ["LATCHED", "STREAM", "BagExistsError", "BagWriter", "Qos"]
