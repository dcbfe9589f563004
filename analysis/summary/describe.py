"""The test as the summary's table shows it: only the fields of its profile, each with its unit, times in ISO 8601.

Which ``TestDescription`` fields a profile uses is read off what ``rig_sim.rig.profiles.command_track`` takes
for it (a step has no frequency, a road no amplitude); units are the ``[unit]`` comments of the message.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping
from typing import Any

__all__ = ["PROFILE_FIELDS", "iso_utc", "test_rows"]

#: fields every test has, then the profile's own (``command_track``'s inputs)
COMMON = ("test_id", "profile", "model", "duration", "start_delay", "sample_period")
PROFILE_FIELDS: dict[str, tuple[str, ...]] = {
    "step": ("mode", "amplitude"),
    "sine": ("mode", "amplitude", "frequency"),
    "sweep": ("mode", "amplitude", "frequency", "frequency_end", "sweep_type"),
    "bounce": ("mode", "amplitude", "frequency"),
    "iso_shaping": ("road_class", "speed", "coherence", "seed"),
    "iso_psd": ("road_class", "speed", "coherence", "seed"),
    "drive_file": ("drive_file",),
    "measured": ("drive_file", "speed"),
}
#: names shown for fields whose message name says less than the profile means by it
LABELS = {("sweep", "frequency"): "frequency (start)", ("measured", "drive_file"): "road file"}


def iso_utc(stamp: Any) -> str:
    """A ``builtin_interfaces/Time`` (dict sec, nanosec) or epoch seconds as ISO 8601 UTC with milliseconds."""
    if isinstance(stamp, Mapping):
        sec, ns = int(stamp.get("sec", 0)), int(stamp.get("nanosec", 0))
    else:
        sec, ns = divmod(round(float(stamp) * 1e9), 1_000_000_000)
    t = dt.datetime.fromtimestamp(sec, tz=dt.UTC) + dt.timedelta(microseconds=ns // 1000)
    return t.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def test_rows(test: Mapping[str, Any], units: Mapping[str, str]) -> list[list[str]]:
    """[field, value, unit] rows of the test description ``test`` for its profile (``units``: field -> unit)."""
    profile = str(test.get("profile", ""))
    names = COMMON + PROFILE_FIELDS.get(profile, tuple(k for k in test if k not in COMMON))
    rows = []
    for name in names:
        if name not in test or name in ("parameters_yaml", "start_stamp"):
            continue
        v = test[name]
        text = format(float(v), "g") if isinstance(v, float) else str(v)
        rows.append([LABELS.get((profile, name), name), text or "–", units.get(name, "")])
    if test.get("start_stamp") not in (None, "", 0):
        rows.append(["start (sample 0)", iso_utc(test["start_stamp"]), "UTC"])
    return rows
