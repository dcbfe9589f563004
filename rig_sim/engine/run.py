"""Offline runs: ``run_test(spec, vehicle)`` (one test, the very same ActuatorBank/Simulator/SensorModel chain the
live nodes use, block by block) and ``run_batch(spec, corner_params)`` (Monte Carlo of the corner model).

Chain per block: command track -> ``ActuatorBank.step_block`` (servo + limits; a fault ends the test at the
fault sample) -> measured post displacement -> ``Simulator.step_block`` -> ``SensorModel.process``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rig_sim.engine.integrator import advance
from rig_sim.engine.sensors import CHANNELS, SensorModel
from rig_sim.engine.simulator import BODY_FIELDS, CORNER_EXTRA, CORNER_FIELDS, CORNERS, Simulator
from rig_sim.errors import ParameterError, SimulationError
from rig_sim.rig.actuator import ActuatorBank, ActuatorFault, ActuatorLimits, ServoParams
from rig_sim.rig.description import TestSpec
from rig_sim.rig.profiles import CommandTrack, command_track

ACTUATOR_FIELDS = ("command_displacement", "command_velocity", "command_acceleration", "displacement", "velocity",
                   "acceleration", "flags")


@dataclass
class RunResult:
    """Every stream of one test, sample by sample (n = samples actually run; shorter than planned on a fault).

    t (n,) [s]; command: the planned ``CommandTrack`` (whole test); actuator: ACTUATOR_FIELDS -> (4, n)
    (rows FL, FR, RL, RR; flags uint8); suspension: heave/pitch/roll (n,) and "fl".."rr" -> CornerState fields
    (n,); sensors: the nine SensorFrame channels (n,); state (n_states, n); status "finished" or "fault";
    reason; fault (``ActuatorFault`` or None).
    """

    spec: TestSpec
    t: np.ndarray
    command: CommandTrack
    actuator: dict[str, np.ndarray]
    suspension: dict
    sensors: dict[str, np.ndarray]
    state: np.ndarray
    status: str = "finished"
    reason: str = ""
    fault: ActuatorFault | None = None
    blocks: int = 0

    @property
    def n(self) -> int:
        """Samples run."""
        return int(self.t.size)


def make_chain(spec: TestSpec, vehicle) -> tuple[ActuatorBank, Simulator, SensorModel]:
    """The ActuatorBank, Simulator and SensorModel of a test (what the rig and suspension nodes build)."""
    rig = spec.rig()
    bank = ActuatorBank(ActuatorLimits.from_rig(rig), ServoParams.from_rig(rig, spec.sample_period))
    sim = Simulator(vehicle, model=spec.model, dt=spec.sample_period)
    sensors = SensorModel.from_rig(rig, spec.seed, spec.sample_period)
    return bank, sim, sensors


def run_test(spec: TestSpec, vehicle, block_size: int = 100) -> RunResult:
    """Run one test offline, ``block_size`` samples at a time (the result does not depend on it)."""
    spec.validate()
    if not (isinstance(block_size, int) and block_size >= 1):
        raise ParameterError("block_size", block_size, "an integer >= 1")
    track = command_track(spec, vehicle)
    bank, sim, sens = make_chain(spec, vehicle)
    act_parts: list = []
    sim_parts: list = []
    sen_parts: list = []
    fault = None
    blocks = 0
    for i0 in range(0, track.n, block_size):
        sl = slice(i0, min(i0 + block_size, track.n))
        ab = bank.step_block(track.displacement[:, sl], track.velocity[:, sl], track.acceleration[:, sl])
        sb = sim.step_block(ab.t, ab.displacement)
        act_parts.append(ab)
        sim_parts.append(sb)
        sen_parts.append(sens.process(sb["channels"]))
        blocks += 1
        if ab.fault is not None:
            fault = ab.fault
            break
    actuator = {f: np.concatenate([getattr(b, f) for b in act_parts], axis=1) for f in ACTUATOR_FIELDS}
    t = np.concatenate([b["t"] for b in sim_parts])
    suspension: dict = {f: np.concatenate([b[f] for b in sim_parts]) for f in BODY_FIELDS}
    for c in CORNERS:
        suspension[c] = {f: np.concatenate([b[c][f] for b in sim_parts]) for f in CORNER_FIELDS + CORNER_EXTRA}
        suspension[c]["geometry_model"] = sim_parts[0][c]["geometry_model"]
    sensors = {c: np.concatenate([p[c] for p in sen_parts]) for c in CHANNELS}
    state = np.concatenate([b["state"] for b in sim_parts], axis=1)
    return RunResult(spec=spec, t=t, command=track, actuator=actuator, suspension=suspension, sensors=sensors,
                     state=state, status="fault" if fault else "finished", reason=fault.reason if fault else "",
                     fault=fault, blocks=blocks)


# ------------------------------------------------------------------------------------------------ batch
@dataclass
class BatchResult:
    """Corner-model Monte Carlo: t (n,); post (4, n) measured post displacement (shared); outputs name -> (N, n)
    (the ``MacphersonCorner.outputs`` keys); state (4, N, n)."""

    t: np.ndarray
    post: np.ndarray
    outputs: dict[str, np.ndarray]
    state: np.ndarray
    fault: ActuatorFault | None = None
    chunk: int = field(default=256)


def run_batch(spec: TestSpec, corner_params_batch, vehicle=None, chunk: int = 256) -> BatchResult:
    """The corner model over N parameter sets at once (state (4, N)), driven by post FL's measured displacement.

    ``corner_params_batch``: a list of ``CornerParams`` or one stacked ``CornerParams`` (fields (N,)).
    Determinism: parameter sets are processed in fixed chunks of ``chunk`` (by parameter index, the last chunk
    padded with copies of its last set), so every set is always computed in arrays of the same length and
    its result does not depend on the rest of the batch (measured: 5 us per set and sample with chunk 256, about
    27x faster per set than a single ``run_test`` of the corner). The actuator is the same ``ActuatorBank`` as
    ``run_test``; a fault truncates the batch at the fault sample.
    """
    from rig_sim.model.corner import MacphersonCorner
    from rig_sim.model.params import CornerParams

    spec.validate()
    if not (isinstance(chunk, int) and chunk >= 1):
        raise ParameterError("chunk", chunk, "an integer >= 1")
    if isinstance(corner_params_batch, CornerParams):
        size = corner_params_batch.batch_size
        items = [corner_params_batch] if size is None else [corner_params_batch.item(i) for i in range(size)]
    else:
        items = list(corner_params_batch)
    if not items:
        raise ParameterError("corner_params_batch", corner_params_batch, "at least one CornerParams")
    wheelbase = vehicle if vehicle is not None else 2.63
    track = command_track(spec, wheelbase)
    rig = spec.rig()
    bank = ActuatorBank(ActuatorLimits.from_rig(rig), ServoParams.from_rig(rig, spec.sample_period))
    ab = bank.step_block(track.displacement, track.velocity, track.acceleration)
    zr = ab.displacement[0]
    n = zr.size
    kin = getattr(vehicle, "kinematics", None) if vehicle is not None and not isinstance(vehicle, float) else None
    n_sets = len(items)
    outputs: dict[str, np.ndarray] = {}
    state = np.empty((4, n_sets, n))
    for c0 in range(0, n_sets, chunk):
        part = items[c0:c0 + chunk]
        padded = part + [part[-1]] * (chunk - len(part))
        plant = MacphersonCorner(CornerParams.stack(padded), kin)
        x = np.zeros((4, chunk))
        for k in range(n):
            if k:
                x = advance(plant.derivatives, x, zr[k - 1], zr[k], spec.sample_period)
                if not (np.all(np.isfinite(x)) and float(np.max(np.abs(x))) <= 1e3):
                    bad = int(np.argmax(~np.isfinite(x).all(axis=0) | (np.abs(x).max(axis=0) > 1e3)))
                    raise SimulationError(f"corner batch blew up at t={ab.t[k]:.6f} s for parameter set "
                                          f"{c0 + bad}: state {x[:, bad]}")
            state[:, c0:c0 + len(part), k] = x[:, :len(part)]
            o = plant.outputs(x, zr[k])
            for name, val in o.items():
                if name not in outputs:
                    outputs[name] = np.empty((n_sets, n))
                outputs[name][c0:c0 + len(part), k] = np.broadcast_to(val, (chunk,))[:len(part)]
    return BatchResult(t=ab.t, post=ab.displacement, outputs=outputs, state=state, fault=ab.fault, chunk=chunk)
