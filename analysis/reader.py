"""The bag reader lives in :mod:`rig_sim.bag.reader` (writer and reader in one package); re-exported here."""

from rig_sim.bag.reader import Bag, BagError, BagWarning, Record, Stream, TopicInfo, open_bag

__all__ = ["Bag", "BagError", "BagWarning", "Record", "Stream", "TopicInfo", "open_bag"]
