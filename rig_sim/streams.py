"""Core blocks -> message dicts (field names of rig_interfaces' .msg files), without ROS.

The live nodes turn these dicts into rclpy messages (``rig_sim.nodes.convert.to_ros``); the batch
engine encodes the very same dicts to CDR for its bag. So a live recording and a batch bag hold the
same contents by construction. Stamps: sample k of a test is stamped ``start_ns + k * period_ns``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rig_sim.layout import BODY_FIELDS, CORNER_STATE_FIELDS, POST_ARRAYS, SENSOR_CHANNELS
from rig_sim.layout import POSTS as POST_FIELDS


def period_ns(sample_period: float) -> int:
    """Sample period [s] -> integer nanoseconds (1 ms -> 1_000_000)."""
    return int(round(sample_period * 1e9))


def sample_stamp_ns(start_ns: int, index: int, sample_period: float) -> int:
    """Stamp [ns] of sample ``index`` of a test whose sample 0 is stamped ``start_ns``."""
    return int(start_ns) + int(index) * period_ns(sample_period)


def time_dict(ns: int) -> dict[str, int]:
    """Integer nanoseconds -> builtin_interfaces/Time fields."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def header_dict(ns: int, frame_id: str) -> dict[str, Any]:
    """std_msgs/Header fields."""
    return {"stamp": time_dict(ns), "frame_id": frame_id}


def block_head(start_ns: int, first_index: int, sample_period: float, count: int, frame_id: str) -> dict[str, Any]:
    """The fields every block message starts with."""
    return {
        "header": header_dict(sample_stamp_ns(start_ns, first_index, sample_period), frame_id),
        "first_index": int(first_index),
        "sample_period": float(sample_period),
        "count": int(count),
    }


def actuator_state_dict(block: Any, start_ns: int) -> dict[str, Any]:
    """``rig_sim.rig.actuator.ActuatorBlock`` -> ActuatorState fields (rows FL, FR, RL, RR)."""
    out = block_head(start_ns, block.first_index, block.sample_period, block.count, "rig")
    for row, post in enumerate(POST_FIELDS):
        d = {name: np.ascontiguousarray(getattr(block, name)[row], dtype=np.float64) for name in POST_ARRAYS}
        d["flags"] = np.ascontiguousarray(block.flags[row], dtype=np.uint8)
        out[post] = d
    return out


def actuator_arrays(msg: dict[str, Any]) -> tuple[int, int, float, np.ndarray, np.ndarray]:
    """ActuatorState dict -> (stamp of first sample [ns], first_index, sample_period [s],
    measured displacement (4, n) [m], measured velocity (4, n) [m/s])."""
    stamp = msg["header"]["stamp"]
    ns = int(stamp["sec"]) * 1_000_000_000 + int(stamp["nanosec"])
    disp = np.vstack([np.asarray(msg[p]["displacement"], dtype=np.float64) for p in POST_FIELDS])
    vel = np.vstack([np.asarray(msg[p]["velocity"], dtype=np.float64) for p in POST_FIELDS])
    return ns, int(msg["first_index"]), float(msg["sample_period"]), disp, vel


def sensor_frame_dict(start_ns: int, first_index: int, sample_period: float, channels: dict[str, np.ndarray]
                      ) -> dict[str, Any]:
    """The nine DAQ channels of one block (``rig_sim.engine.sensors.SensorModel.process`` output) -> SensorFrame."""
    count = int(np.asarray(channels[SENSOR_CHANNELS[0]]).size)
    out = block_head(start_ns, first_index, sample_period, count, "vehicle")
    for c in SENSOR_CHANNELS:
        out[c] = np.ascontiguousarray(channels[c], dtype=np.float64)
    return out


def suspension_state_dict(start_ns: int, first_index: int, sample_period: float, block: dict[str, Any]
                          ) -> dict[str, Any]:
    """A ``Simulator.step_block`` output block -> SuspensionState fields."""
    count = int(np.asarray(block["heave"]).size)
    out = block_head(start_ns, first_index, sample_period, count, "vehicle")
    for f in BODY_FIELDS:
        out[f] = np.ascontiguousarray(block[f], dtype=np.float64)
    for c in POST_FIELDS:
        corner = block[c]
        d: dict[str, Any] = {"geometry_model": bool(corner["geometry_model"])}
        for f in CORNER_STATE_FIELDS:
            d[f] = np.ascontiguousarray(corner[f], dtype=np.float64)
        out[c] = d
    return out


def metadata_record(values: dict[str, Any]) -> dict[str, str]:
    """A dict of values -> an MCAP metadata record (str -> str): strings as they are, others as JSON."""
    import json

    def text(v: Any) -> str:
        if isinstance(v, str):
            return v
        if isinstance(v, np.generic):
            v = v.item()
        return json.dumps(v.tolist() if isinstance(v, np.ndarray) else v)

    return {str(k): text(v) for k, v in values.items()}
