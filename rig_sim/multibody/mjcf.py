"""Small helpers to write MJCF as data (``xml.etree.ElementTree``): numbers in full precision, vectors."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable

import numpy as np


def num(v: float) -> str:
    """A float as MJCF text, round-trip exact (repr)."""
    return repr(float(v))


def vec(v: Iterable[float]) -> str:
    """A vector as MJCF text, every component round-trip exact."""
    return " ".join(num(x) for x in np.asarray(list(v), dtype=float).ravel())


def sub(parent: ET.Element, tag: str, **attrs: object) -> ET.Element:
    """A child element; attribute values: str as is, floats via :func:`num`, sequences via :func:`vec`."""
    out = {}
    for k, v in attrs.items():
        if v is None:
            continue
        if isinstance(v, str):
            out[k] = v
        elif isinstance(v, (int, np.integer)) and not isinstance(v, bool):
            out[k] = str(int(v))
        elif isinstance(v, (float, np.floating)):
            out[k] = num(v)
        else:
            out[k] = vec(v)
    return ET.SubElement(parent, tag, out)


def to_xml(root: ET.Element) -> str:
    """The MJCF text of ``root``."""
    return ET.tostring(root, encoding="unicode")
