"""The rig node's parameters: the test and rig parameters generated from the core's dataclasses, and the node's own.

Each default, meaning, unit and range of a test or rig parameter is its field's own (``rig_sim.rig.fields``), so the
node accepts exactly what the core's validation accepts; the node parameters say how the node runs a test.
"""

from __future__ import annotations

from rig_sim.nodes import nodeutil
from rig_sim.nodes.nodeutil import Param
from rig_sim.rig import preflight
from rig_sim.rig.description import RigParameters, TestSpec

ON_CONSUMER_LOST = ("abort", "continue")

#: Generated from the core's dataclasses: each default, meaning, unit and range is the field's own (FieldSpec).
TEST_PARAMETERS: list[Param] = nodeutil.params_of(TestSpec, exclude=("test_id", "start_stamp", "parameters_yaml"))
RIG_PARAMETERS: list[Param] = nodeutil.params_of(RigParameters)
NODE_PARAMETERS: list[Param] = [
    Param("block_size", 50, "samples per published message (1 = one message per sample) [-]", (1, 10000)),
    Param("real_time_factor", 1.0, "test time / wall time [-]; 0 = as fast as the consumers allow", (0.0, 1000.0)),
    Param("consumers", ["suspension"], "consumers (node names) that gate the start, the as-fast-as-possible mode "
          "and are watched for loss", None),
    Param("window_blocks", 20, "blocks a consumer may lag behind in as-fast-as-possible mode [-]", (1, 100000)),
    Param("autostart", False, "start the test described by the parameters when the node starts", None),
    Param("autostart_wait", 10.0, "autostart waits up to this long [s] for one subscriber of the actuator state per "
          "consumer", (0.0, 3600.0)),
    Param("exit_on_finish", False, "shut the node down when the test has finished or faulted", None),
    Param("vehicle", "", "vehicle YAML (wheelbase for the road delay); empty = the Logan default", None),
    Param("test_id", "", "id of the autostarted test; empty = profile + start time", None),
    Param("on_consumer_lost", "abort", "what a lost consumer (no progress for consumer_timeout, or gone from the "
          "graph) does to the running test", ON_CONSUMER_LOST),
    Param("consumer_timeout", 5.0, "a consumer with work outstanding and no progress for this long is lost [s]",
          (0.1, 3600.0)),
    Param("preflight", preflight.CHOICES[0], "a test whose posts would pass a stroke, velocity or acceleration "
          "limit (pre-flight check of its command track before anything moves): refuse it, or allow it (run into the "
          "limit: the rig faults there; stated in the log)", preflight.CHOICES),
]
ALL_PARAMETERS = TEST_PARAMETERS + RIG_PARAMETERS + NODE_PARAMETERS
