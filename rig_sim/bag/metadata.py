"""metadata.yaml of a rosbag2 bag, composed (not constructed) and read from its YAML nodes.

Only the two keys the reader needs to find the files are taken from the composed nodes (libyaml, C); the whole
``rosbag2_bagfile_information`` map is constructed only when asked for (construction is half of a full load).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from rig_sim.bag.errors import BagError
from rig_sim.errors import safe_loader

_MISSING = object()


def yaml_key(node: yaml.Node, key: str, default: Any = _MISSING) -> Any:
    """The value node of ``key`` in a composed YAML mapping (a plain string for scalars); KeyError if absent."""
    if not isinstance(node, yaml.MappingNode):
        raise TypeError(f"not a mapping where {key!r} is looked for")
    for k, v in node.value:
        if isinstance(k, yaml.ScalarNode) and k.value == key:
            return yaml_scalar(v) if isinstance(v, yaml.ScalarNode) else v
    if default is _MISSING:
        raise KeyError(key)
    return default


def yaml_scalar(node: yaml.Node) -> str:
    """The text of a scalar node; TypeError for a list or map."""
    if not isinstance(node, yaml.ScalarNode):
        raise TypeError("a list or map where a value is expected")
    return node.value


def read_bag_info(meta: Path) -> tuple[yaml.Node, list[str]]:
    """metadata.yaml's ``rosbag2_bagfile_information`` node and its ``relative_file_paths``.

    Raises BagError for a storage other than MCAP; any other exception for a file that is not a usable
    metadata.yaml (the caller warns and falls back to the files found).
    """
    doc = yaml.compose(meta.read_text(encoding="utf-8"), Loader=safe_loader())
    node = yaml_key(doc, "rosbag2_bagfile_information")
    storage = yaml_key(node, "storage_identifier", "mcap")
    if storage != "mcap":
        raise BagError(f"{meta}: storage_identifier {storage!r}: only MCAP bags are supported")
    files = yaml_key(node, "relative_file_paths")
    if not isinstance(files, yaml.SequenceNode):
        raise TypeError("relative_file_paths is not a list")
    return node, [yaml_scalar(p) for p in files.value]


def construct(node: yaml.Node) -> dict:
    """The composed node as Python data (the full map of :func:`read_bag_info`'s node)."""
    return yaml.constructor.SafeConstructor().construct_document(node)
