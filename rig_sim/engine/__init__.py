"""Simulation engine: fixed-step RK4, incremental ``Simulator``, DAQ ``SensorModel``, ``run_test``/``run_batch``."""

from rig_sim.engine.run import BatchResult, RunResult, run_batch, run_test
from rig_sim.engine.sensors import CHANNELS, SensorModel
from rig_sim.engine.simulator import BlowUp, Simulator

__all__ = ["CHANNELS", "BatchResult", "BlowUp", "RunResult", "SensorModel", "Simulator", "run_batch", "run_test"]
