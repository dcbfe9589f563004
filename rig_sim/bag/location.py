"""Which MCAP files make a bag: a single ``.mcap``, or a bag directory's files (metadata.yaml's list and the
``.mcap`` files found, in split order), each surprise a :class:`BagWarning`."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from rig_sim.bag.errors import BagError, warn
from rig_sim.bag.metadata import read_bag_info

_SPLIT_RE = re.compile(r"_(\d+)\.mcap$")


def split_index(p: Path) -> tuple[int, str]:
    """Sort key of a split file: rosbag2's ``<name>_<n>.mcap`` number, then the name."""
    m = _SPLIT_RE.search(p.name)
    return (int(m.group(1)) if m else 0, p.name)


def locate(path: Path) -> tuple[list[Path], yaml.Node | None]:
    """The MCAP files of the bag at ``path`` and metadata.yaml's composed information node (None: none usable).

    Listed files that are missing and files found but not listed are warned about; the files read are both.
    """
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if path.is_file():
        return [path], None
    meta = path / "metadata.yaml"
    found = sorted(path.glob("*.mcap"), key=split_index)
    info_node = None
    if meta.exists():
        try:
            node, names = read_bag_info(meta)
            listed = [path / Path(name).name for name in names]
            info_node = node
            missing = [p for p in listed if not p.exists()]
            if missing:
                warn(f"{meta}: listed files missing: {[m.name for m in missing]}")
            listed = [p for p in listed if p.exists()]
            extra = [p for p in found if p not in listed]
            if extra:
                warn(f"{meta}: files not listed, read too: {[e.name for e in extra]}")
            found = sorted(set(listed) | set(found), key=split_index)
        except BagError:
            raise
        except Exception as exc:
            info_node = None
            warn(f"{meta}: unreadable ({type(exc).__name__}: {exc}); using the .mcap files found")
    else:
        warn(f"{path}: no metadata.yaml; using the .mcap files found")
    if not found:
        raise BagError(f"{path}: no .mcap file in the bag directory")
    return found, info_node
