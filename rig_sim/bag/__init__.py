"""rosbag2-compatible MCAP bags (ROS 2 Jazzy layout): writing and reading, on the ``mcap`` and ``rosbags`` libraries.

- :mod:`rig_sim.bag.typesys`: our message types (from the .msg files) + the standard ones; schema texts.
- :mod:`rig_sim.bag.serde`: CDR encode/decode of messages as dicts (rosbags' serde), type layouts.
- :mod:`rig_sim.bag.qos`: QoS profiles in rosbag2's format (the profiles: ``rig_sim.topics.QOS``).
- :mod:`rig_sim.bag.writer`: :class:`BagWriter`.
- :mod:`rig_sim.bag.reader`: :func:`open_bag` (also re-exported by ``analysis.reader``).
"""

from rig_sim.bag.qos import Qos
from rig_sim.bag.reader import BagError, BagWarning, open_bag
from rig_sim.bag.writer import BagExistsError, BagWriter

__all__ = ["BagError", "BagExistsError", "BagWarning", "BagWriter", "Qos", "open_bag"]
