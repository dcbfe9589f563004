"""Incremental vehicle simulation on the rig: ``Simulator(vehicle, model, dt).step_block(t, zr)``.

Sample 0 after ``reset()`` is the initial state (static equilibrium, x = 0). Sample k >= 1 is reached from
sample k-1 by RK4 (the compiled loop ``kernel.simulate``, ``integrator.advance``'s operations in the same order)
with the post displacements zr linearly interpolated between the two samples -- causal, so the suspension node
computes sample k as soon as it has received it. Outputs are evaluated per sample, one sample at a time, so the
result is bit for bit the same however the samples are split into blocks.

model="full_vehicle": ``rig_sim.model.full_vehicle.FullVehicle`` (body heave/pitch/roll + 4 corners) driven
by all four posts. model="corner": the paper's 2-DOF Macpherson corner (``MacphersonCorner(vehicle.front)``)
driven by post FL only, read as a body constrained to heave on four identical corners with identical inputs:
heave = zs, pitch = roll = 0, all four corner states equal the corner, every body accelerometer reads zs_ddot.

A non-finite or absurd state (|x_i| > ``max_abs_state``) raises ``SimulationError`` naming time and state;
nothing non-finite is ever returned.
"""

from __future__ import annotations

import math

import numpy as np

from rig_sim.engine import kernel
from rig_sim.engine.sensors import ideal_channels
from rig_sim.errors import ParameterError, SimulationError, one_of
from rig_sim.layout import BODY_FIELDS, CORNERS
from rig_sim.layout import CORNER_STATE_FIELDS as CORNER_FIELDS
from rig_sim.model.corner_eqs import N_OUTPUTS as N_CORNER_OUTPUTS
from rig_sim.model.corner_eqs import OUTPUTS as CORNER_OUTPUTS
from rig_sim.model.vehicle_eqs import BODY_OUTPUTS, VY_CORNER, VY_SENSOR
from rig_sim.rig.description import MODELS

#: the accelerations the DAQ needs beside CornerState.msg's fields (``CORNER_FIELDS``)
CORNER_EXTRA = ("zs_ddot", "zu_ddot")
CORNER_INDEX = {f: i for i, f in enumerate(CORNER_OUTPUTS)}
VEHICLE_INDEX = {f: i for i, f in enumerate(BODY_OUTPUTS)}
class BlowUp(SimulationError):
    """A non-finite or runaway state stopped a simulation. Attributes: ``model``; ``t`` [s] and ``sample`` (index)
    of the first bad sample; ``state`` (n_states,) there; ``set_index`` (the parameter set of a batch, None for
    the live Simulator); ``post`` (4,) the post input at that sample [m] (None if unknown)."""

    def __init__(self, model: str, t: float, sample: int, state: np.ndarray, set_index: int | None = None,
                 post: np.ndarray | None = None) -> None:
        self.model, self.t, self.sample, self.set_index = model, float(t), int(sample), set_index
        self.state = np.asarray(state, dtype=float)
        self.post = None if post is None else np.asarray(post, dtype=float)
        where = "" if set_index is None else f" for parameter set {set_index}"
        msg = (f"simulation ({model}) blew up at t={self.t:.6f} s (sample {self.sample}){where}: "
               f"state {np.array2string(self.state, precision=4)}")
        if self.post is not None:
            msg += f", post input {np.array2string(self.post, precision=4)}"
        super().__init__(msg)

    def __reduce__(self):  # picklable across process pools (the attributes, not the text)
        return (BlowUp, (self.model, self.t, self.sample, self.state, self.set_index, self.post))


class Simulator:
    """Vehicle on the rig, stepped block by block. See the module doc.

    vehicle: ``VehicleParams``; model: "full_vehicle" or "corner"; dt: sample period [s]; substeps: RK4 steps
    per sample; corner_params: override of ``vehicle.front`` for model="corner" (one set: many sets run in
    ``run_batch``); max_abs_state: blow-up bound on every state component (m, m/s, rad, rad/s).
    """

    def __init__(self, vehicle, model: str = "full_vehicle", dt: float = 0.001, substeps: int = 1,
                 corner_params=None, max_abs_state: float = 1e3) -> None:
        if model not in MODELS:
            raise ParameterError("model", model, one_of(list(MODELS)))
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ParameterError("dt", dt, "a finite sample period > 0 s")
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ParameterError("substeps", substeps, "an integer >= 1")
        self.vehicle = vehicle
        self.model = model
        self.dt = float(dt)
        self.substeps = substeps
        self.max_abs_state = float(max_abs_state)
        if model == "corner":
            from rig_sim.model.corner import MacphersonCorner

            self.plant = MacphersonCorner(corner_params if corner_params is not None else vehicle.front,
                                          getattr(vehicle, "kinematics", None))
            if self.plant.batch_size:
                raise ParameterError("corner_params", f"{self.plant.batch_size} sets", "one parameter set "
                                     "(several sets: rig_sim.engine.run_batch)")
        else:
            from rig_sim.model.full_vehicle import FullVehicle

            self.plant = FullVehicle(vehicle)
        self.n_states = int(self.plant.n_states)
        self._kmodel = kernel.model_tag(model)
        self._d = np.ascontiguousarray((self.plant.vectors if model == "corner" else self.plant.vector)[0],
                                       dtype=float)
        self._ny = kernel.n_outputs(model, self._d)
        self._sel = np.arange(self._ny, dtype=np.int64)
        self.reset()

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Back to the start: state x0 (default 0 = static equilibrium); the next sample is index 0."""
        self.x = np.zeros(self.n_states) if x0 is None else np.array(x0, dtype=float).reshape(self.n_states)
        self._u_prev = None
        self._t_prev: float | None = None
        self.index = 0

    def step_block(self, t: np.ndarray, zr: np.ndarray) -> dict:
        """Advance through the samples ``t`` (n,) [s] with post displacements ``zr`` (4, n) [m] (FL, FR, RL, RR).

        Returns a dict: "t" (n,), "first_index", "heave", "pitch", "roll" (n,) [m, rad], "fl".."rr" dicts of
        (n,) arrays (CornerState fields + zs_ddot, zu_ddot; "geometry_model" bool), "channels" (the nine ideal
        SensorFrame channels) and "state" (n_states, n).
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        zr = np.asarray(zr, dtype=float)
        if zr.shape != (4, t.size):
            raise ParameterError("zr", zr.shape, f"shape (4, {t.size}) matching t")
        if not np.all(np.isfinite(zr)):
            raise ParameterError("zr", "non-finite", "finite post displacements")
        n = t.size
        if n:
            prev = self._t_prev
            steps = np.diff(t) if prev is None else np.diff(np.concatenate(([prev], t)))
            if steps.size and np.max(np.abs(steps - self.dt)) > 1e-6 * self.dt:
                raise ParameterError("t", f"sample spacing {steps.min()}..{steps.max()} s", f"consecutive samples "
                                     f"{self.dt} s apart (continuing from the previous block)")
            self._t_prev = float(t[-1])
        block = self._step(t, zr, n)
        block["t"] = t
        block["first_index"] = self.index
        block["channels"] = ideal_channels(block, self.model)
        self.index += n
        return block

    def _blown_up(self, t: float, k: int, x, zr_col) -> BlowUp:
        return BlowUp(self.model, t, self.index + k, np.asarray(x, dtype=float), post=np.asarray(zr_col))

    def _step(self, t: np.ndarray, zr: np.ndarray, n: int) -> dict:
        """The compiled loop (``kernel.simulate``) over the block: states and every output of each sample.

        Bit for bit the plain per-sample transcription of tests/oracle_models.py (``integrator.advance``'s
        operations in the same order, outputs as the one-sample evaluation), so nothing depends on the block split.
        """
        x = self.x.copy()
        up = np.zeros(4) if self._u_prev is None else np.array(self._u_prev, dtype=float)
        Y = np.empty((self._ny, n))
        states = np.empty((self.n_states, n))
        U = np.ascontiguousarray(zr, dtype=float)
        k = kernel.simulate(self._kmodel, self._d, x, up, self._u_prev is not None, U, self.dt, self.substeps,
                            self.max_abs_state, self._sel, True, Y, states, True)
        if k >= 0:
            raise self._blown_up(float(t[k]), k, x, zr[:, k])
        self.x = x
        if n:
            self._u_prev = up
        return self._block_of(Y, states, n)

    def _block_of(self, Y: np.ndarray, states: np.ndarray, n: int) -> dict:
        """The ``step_block`` layout of the compiled outputs Y (n_outputs, n)."""
        if self.model == "corner":
            c = {f: Y[CORNER_INDEX[f]] for f in CORNER_FIELDS + CORNER_EXTRA}
            block: dict = {"heave": c["zs"].copy(), "pitch": np.zeros(n), "roll": np.zeros(n)}
            for name in CORNERS:
                d = {k: v.copy() for k, v in c.items()}
                d["geometry_model"] = True
                block[name] = d
        else:
            block = {f: Y[VEHICLE_INDEX[f]] for f in BODY_FIELDS}
            kinds = self.plant.kinds
            for i, name in enumerate(CORNERS):
                o = VY_CORNER + i * N_CORNER_OUTPUTS
                d = {f: Y[o + CORNER_INDEX[f]] for f in CORNER_FIELDS + CORNER_EXTRA}
                d["geometry_model"] = kinds[i] == "geometry"
                block[name] = d
            block["sensor_acc"] = {s: Y[VY_SENSOR + j] for j, s in enumerate(self.plant.sensor_names)}
        block["state"] = states
        return block
