"""QoS profiles as rosbag2 (Jazzy, metadata version 9) stores them.

rosbag2 stores the QoS profiles a topic's publishers offered, twice:

* in ``metadata.yaml`` (version 9): ``offered_qos_profiles`` is a YAML *list* of maps;
* in the MCAP channel metadata ``offered_qos_profiles``: the same list dumped to YAML *text*
  (``rosbag2_storage::serialize_rclcpp_qos_vector``).

Policies are the lower-case rmw names (``keep_last``, ``reliable``, ``transient_local``, ...), durations
``{sec, nsec}``; ``RMW_DURATION_INFINITE`` is ``{sec: 9223372036, nsec: 854775807}``, which is what
rmw_fastrtps reports for an unset deadline / lifespan / lease duration.

The profiles themselves are in one table, :data:`rig_sim.topics.QOS`; this module only converts them.
rosbag2 records what the DDS graph reports for each publisher, and on Jazzy (rmw_fastrtps) the graph
reports ``history: unknown``, ``depth: 0`` (discovery does not carry them) with the offered reliability,
durability, deadline, lifespan and liveliness: :func:`offered` gives that record for a profile of the table.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import yaml

from rig_sim import topics

INFINITE: tuple[int, int] = (9223372036, 854775807)
"""RMW_DURATION_INFINITE as (sec, nsec)."""

_HISTORY = {"system_default", "keep_last", "keep_all", "unknown"}
_RELIABILITY = {"system_default", "reliable", "best_effort", "unknown", "best_available"}
_DURABILITY = {"system_default", "transient_local", "volatile", "unknown", "best_available"}
_LIVELINESS = {"system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown", "best_available"}


@dataclass(frozen=True)
class Qos:
    """One offered QoS profile (rmw names; durations as (sec, nsec))."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline: tuple[int, int] = field(default=INFINITE)
    lifespan: tuple[int, int] = field(default=INFINITE)
    liveliness: str = "automatic"
    liveliness_lease_duration: tuple[int, int] = field(default=INFINITE)
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, allowed in (
            ("history", _HISTORY),
            ("reliability", _RELIABILITY),
            ("durability", _DURABILITY),
            ("liveliness", _LIVELINESS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"QoS {name}={getattr(self, name)!r} is invalid: allowed {sorted(allowed)}")

    def to_dict(self) -> dict:
        """Return the map rosbag2 writes (key order as rosbag2's YAML encoder)."""
        d = asdict(self)
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            sec, nsec = d[key]
            d[key] = {"sec": int(sec), "nsec": int(nsec)}
        return {
            "history": d["history"],
            "depth": int(d["depth"]),
            "reliability": d["reliability"],
            "durability": d["durability"],
            "deadline": d["deadline"],
            "lifespan": d["lifespan"],
            "liveliness": d["liveliness"],
            "liveliness_lease_duration": d["liveliness_lease_duration"],
            "avoid_ros_namespace_conventions": bool(d["avoid_ros_namespace_conventions"]),
        }


QosLike = Qos | Mapping


def offered(spec: Mapping) -> Qos:
    """The profile rosbag2 records for a publisher offering ``spec`` (a :data:`rig_sim.topics.QOS` entry).

    History and depth are what the Jazzy graph reports for any publisher (``unknown``, 0); the rest is ``spec``.
    """
    return Qos(history="unknown", depth=0, reliability=spec["reliability"], durability=spec["durability"])


def offered_for(topic: str) -> Qos:
    """:func:`offered` of ``topic``'s profile in :data:`rig_sim.topics.RECORDED` (else rclpy's default profile)."""
    spec = topics.RECORDED[topic][1] if topic in topics.RECORDED else topics.QOS["default"]
    return offered(spec)


def normalise(profiles: Sequence[QosLike] | QosLike | None) -> list[dict]:
    """Return a list of rosbag2 QoS maps from Qos objects / maps (None -> [])."""
    if profiles is None:
        return []
    if isinstance(profiles, (Qos, Mapping)):
        profiles = [profiles]
    out = []
    for p in profiles:
        if isinstance(p, Qos):
            out.append(p.to_dict())
        else:
            base = Qos().to_dict()
            base.update(dict(p))
            out.append(base)
    return out


def to_yaml_text(profiles: list[dict]) -> str:
    """YAML text of the profile list, as stored in the MCAP channel metadata (``""`` for none)."""
    if not profiles:
        return ""
    return _yaml_text(repr(profiles))


@lru_cache(maxsize=256)
def _yaml_text(key: str) -> str:
    """The dump of a profile list given by its repr (profiles repeat: campaigns write the same ones 1000s of times)."""
    import ast

    return yaml.safe_dump(ast.literal_eval(key), sort_keys=False, default_flow_style=False)


#: (profiles, their YAML text) by (topic, Qos objects): campaigns add the same topics to thousands of bags
_PROFILES_CACHE: dict[tuple, tuple[list[dict], str]] = {}


def profiles_and_text(topic: str, given: Sequence[QosLike] | QosLike | None) -> tuple[list[dict], str]:
    """:func:`normalise` of ``given`` (None: the topic's offered profile) and its channel-metadata YAML text (the
    writer's ``offered_qos_profiles``), cached by value."""
    if given is None:
        key: tuple | None = (topic,)
    elif isinstance(given, Qos):
        key = ("", given)
    elif isinstance(given, (list, tuple)) and all(isinstance(q, Qos) for q in given):
        key = ("", *given)
    else:
        key = None  # maps: not hashable, taken as they are
    hit = _PROFILES_CACHE.get(key) if key is not None else None
    if hit is None:
        profiles = normalise(offered_for(topic) if given is None else given)
        hit = (profiles, to_yaml_text(profiles))
        if key is not None:
            if len(_PROFILES_CACHE) > 1024:
                _PROFILES_CACHE.clear()
            _PROFILES_CACHE[key] = hit
    return hit
