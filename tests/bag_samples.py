"""Sample rig_sim bags for the bag tests: deterministic block messages of every stream type."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np

from rig_sim import topics
from rig_sim.bag import BagWriter, qos, serde, typesys

STORE = typesys.typestore()
SENSOR = "rig_interfaces/msg/SensorFrame"
ACTUATOR = "rig_interfaces/msg/ActuatorState"
STATE = "rig_interfaces/msg/SuspensionState"
TOPICS = {"/suspension/sensors": SENSOR, "/rig/actuator_state": ACTUATOR, "/suspension/state": STATE}
DT = 1e-3
T0_NS = 1_700_000_000_123_456_789  # a wall-clock like stamp [ns]


def _array_fields(msgtype: str) -> list[tuple[str, str]]:
    """(name, element type) of the primitive sequences of a message type."""
    return [(n, d[1][0][1][0]) for n, d in STORE.fielddefs[msgtype][1] if d[0] == 4 and d[1][0][0] == 1]


def value(name: str, index: np.ndarray) -> np.ndarray:
    """The deterministic value of field ``name`` at sample ``index``."""
    return np.sin(index * 1e-2 + (zlib.crc32(name.encode()) % 1000) * 1e-3)


def block(msgtype: str, first: int, n: int) -> dict:
    """A block message of ``n`` samples from sample ``first``; field values from :func:`value`."""
    idx = np.arange(first, first + n)

    def fill(t: str, prefix: str) -> dict:
        out: dict = {}
        for name, desc in STORE.fielddefs[t][1]:
            if desc[0] == 2:
                out[name] = fill(desc[1], prefix + name + ".")
            elif desc[0] == 4:
                elem = desc[1][0][1][0]
                v = value(prefix + name, idx)
                out[name] = (np.abs(v) * 10).astype(np.uint8) if elem == "uint8" else v
            elif desc[1][0] == "bool":
                out[name] = prefix.startswith(("fl", "fr"))
        return out

    msg = fill(msgtype, "")
    msg.update(
        header=serde.header(T0_NS + round(first * DT * 1e9), "vehicle"), first_index=first, sample_period=DT, count=n
    )
    return msg


def sample_test_description() -> dict:
    """A TestDescription dict (fields not set here keep their zero value)."""
    msg = serde.zero_message("rig_interfaces/msg/TestDescription")
    msg.update(
        {
            "test_id": "step-20261212T200000",
            "profile": "step",
            "mode": "heave",
            "amplitude": 0.02,
            "frequency": 1.0,
            "frequency_end": 0.0,
            "sweep_type": "log",
            "road_class": "",
            "speed": 0.0,
            "coherence": 0.0,
            "seed": 3,
            "duration": 2.0,
            "start_delay": 0.5,
            "sample_period": DT,
            "drive_file": "",
            "model": "full_vehicle",
            "parameters_yaml": "servo: {bandwidth: 15.0}\n",
        }
    )
    return msg


def write_sample_bag(path: Path, blocks: int = 20, n: int = 100, **writer_kw: object) -> BagWriter:
    """Write a bag with ``blocks`` blocks of ``n`` samples on each stream topic, /rig/test and metadata."""
    with BagWriter(path, **writer_kw) as w:
        w.add_topic("/rig/test", "rig_interfaces/msg/TestDescription", qos.offered(topics.QOS["latched"]))
        w.write_message("/rig/test", sample_test_description(), T0_NS)
        for topic, typ in TOPICS.items():
            w.add_topic(topic, typ)
        w.write_metadata("rig_sim", {"test_id": "step-20261212T200000", "parameters": {"k": 1.5, "n": [1, 2]}})
        for b in range(blocks):
            for topic, typ in TOPICS.items():
                log = T0_NS + round(((b + 1) * n - 1) * DT * 1e9) + 250_000  # after the last sample of the block
                w.write_message(topic, block(typ, b * n, n), log)
    return w
