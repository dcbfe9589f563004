"""Incremental vehicle simulation on the rig: ``Simulator(vehicle, model, dt).step_block(t, zr)``.

Sample 0 after ``reset()`` is the initial state (static equilibrium, x = 0). Sample k >= 1 is reached from
sample k-1 by RK4 (``integrator.advance``) with the post displacements zr linearly interpolated between the two
samples -- causal, so the suspension node computes sample k as soon as it has received it. Outputs are
evaluated per sample, one sample at a time, so the result is bit for bit the same however the samples are
split into blocks.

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

from rig_sim.engine.integrator import advance
from rig_sim.engine.sensors import ideal_channels
from rig_sim.errors import ParameterError, SimulationError

CORNERS = ("fl", "fr", "rl", "rr")
#: CornerState.msg float fields, plus the accelerations the DAQ needs.
CORNER_FIELDS = (
    "zs", "theta", "theta_dot", "theta_ddot", "zu", "strut_length_change", "strut_length_rate", "d", "v",
    "camber", "caster", "kingpin",
)
CORNER_EXTRA = ("zs_ddot", "zu_ddot")
BODY_FIELDS = ("heave", "pitch", "roll")
MODELS = ("full_vehicle", "corner")
#: Blocks shorter than this use the one-sample outputs per sample: a vectorised evaluation costs ~0.8 ms of
#: numpy call overhead whatever n, one sample ~80 us (both give the same bits; docs/performance.md).
SERIES_MIN_SAMPLES = 10


def _advance_list(f, g, x: list, u0, u1, dt: float, substeps: int, scalar_u: bool) -> list:
    """``integrator.advance`` on Python lists (u a float if ``scalar_u`` else a list): the same operations on
    each element in the same order as the numpy version, hence the same bits."""
    if substeps == 1:
        return _rk4_list(f, g, x, u0, u1, dt, scalar_u)
    h = dt / substeps
    du = u1 - u0 if scalar_u else [b - a for a, b in zip(u0, u1)]
    for j in range(substeps):
        if j:
            c = j / substeps
            ua = u0 + c * du if scalar_u else [a + c * d for a, d in zip(u0, du)]
        else:
            ua = u0
        if j + 1 < substeps:
            c = (j + 1) / substeps
            ub = u0 + c * du if scalar_u else [a + c * d for a, d in zip(u0, du)]
        else:
            ub = u1
        x = _rk4_list(f, g, x, ua, ub, h, scalar_u)
    return x


def _rk4_list(f, g, x: list, u0, u1, dt: float, scalar_u: bool) -> list:
    """``integrator.rk4_step`` on Python lists (see ``_advance_list``); f(x, u) = xdot, g(x, k, h, u) =
    f(x + h k, u)."""
    um = 0.5 * (u0 + u1) if scalar_u else [0.5 * (a + b) for a, b in zip(u0, u1)]
    h2 = 0.5 * dt
    k1 = f(x, u0)
    k2 = g(x, k1, h2, um)
    k3 = g(x, k2, h2, um)
    k4 = g(x, k3, dt, u1)
    c = dt / 6.0
    return [a + c * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]


class Simulator:
    """Vehicle on the rig, stepped block by block. See the module doc.

    vehicle: ``VehicleParams``; model: "full_vehicle" or "corner"; dt: sample period [s]; substeps: RK4 steps
    per sample; corner_params: override of ``vehicle.front`` for model="corner"; max_abs_state: blow-up bound
    on every state component (m, m/s, rad, rad/s).
    """

    def __init__(self, vehicle, model: str = "full_vehicle", dt: float = 0.001, substeps: int = 1,
                 corner_params=None, max_abs_state: float = 1e3, plant=None) -> None:
        if model not in MODELS:
            raise ParameterError("model", model, f"one of {list(MODELS)}")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ParameterError("dt", dt, "a finite sample period > 0 s")
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ParameterError("substeps", substeps, "an integer >= 1")
        self.vehicle = vehicle
        self.model = model
        self.dt = float(dt)
        self.substeps = substeps
        self.max_abs_state = float(max_abs_state)
        if plant is not None:  # a ready model object (tests, batch)
            self.plant = plant
        elif model == "corner":
            from rig_sim.model.corner import MacphersonCorner

            self.plant = MacphersonCorner(corner_params if corner_params is not None else vehicle.front,
                                          getattr(vehicle, "kinematics", None))
        else:
            from rig_sim.model.full_vehicle import FullVehicle

            self.plant = FullVehicle(vehicle)
        self.n_states = int(self.plant.n_states)
        # fast path: the package's models (plain-float RK4 + block-vectorised outputs); any other plant object
        # (tests) goes through the generic per-sample path
        from rig_sim.model.corner import MacphersonCorner
        from rig_sim.model.full_vehicle import FullVehicle

        self._fast = (isinstance(self.plant, FullVehicle) and model == "full_vehicle") or (
            isinstance(self.plant, MacphersonCorner) and model == "corner" and not self.plant.batch_size)
        self.reset()

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Back to the start: state x0 (default 0 = static equilibrium); the next sample is index 0."""
        self.x = np.zeros(self.n_states) if x0 is None else np.array(x0, dtype=float).reshape(self.n_states)
        self._u_prev = None
        self._t_prev: float | None = None
        self.index = 0

    def _input(self, zr_col: np.ndarray):
        return float(zr_col[0]) if self.model == "corner" else zr_col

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
        if self._fast:
            block = self._step_fast(t, zr, n)
        else:
            block = self._step_generic(t, zr, n)
        block["t"] = t
        block["first_index"] = self.index
        block["channels"] = ideal_channels(block, self.model)
        self.index += n
        return block

    def _blown_up(self, t: float, k: int, x, zr_col) -> SimulationError:
        return SimulationError(
            f"simulation ({self.model}) blew up at t={t:.6f} s (sample {self.index + k}): "
            f"state {np.array2string(np.asarray(x, dtype=float), precision=4)}, "
            f"post input {np.array2string(np.asarray(zr_col), precision=4)}"
        )

    # ------------------------------------------------------------------ fast path (the package's models)
    def _step_fast(self, t: np.ndarray, zr: np.ndarray, n: int) -> dict:
        """RK4 on plain Python floats sample by sample (``plant.xdot_list``), then the outputs once for the
        whole block, vectorised over the n samples (``plant.outputs`` of (n_states, n) states).

        Bit for bit the generic path: the list RK4 performs the numpy RK4's operations element by element in
        the same order, and the vectorised outputs are element-by-element transcriptions of the one-sample
        formulas (libm transcendentals), so neither the states nor the outputs depend on the block split.
        """
        corner = self.model == "corner"
        us = zr[0].tolist() if corner else zr.T.tolist()
        f, g = self.plant.xdot_list, self.plant.xdot_stage
        dt, sub, bound = self.dt, self.substeps, self.max_abs_state
        x = self.x.tolist()
        up = self._u_prev
        rows = []
        for k in range(n):
            uk = us[k]
            if up is not None:
                x = _advance_list(f, g, x, up, uk, dt, sub, corner)
                if not (max(map(abs, x)) <= bound and math.isfinite(sum(x))):
                    raise self._blown_up(float(t[k]), k, x, zr[:, k])
            rows.append(x)
            up = uk
        self.x, self._u_prev = np.array(x, dtype=float), up
        states = np.array(rows, dtype=float).T.copy() if n else np.empty((self.n_states, 0))
        if n < SERIES_MIN_SAMPLES:  # tiny blocks: the one-sample outputs (same bits, less numpy overhead)
            samples = [self.plant.outputs(states[:, k], us[k]) for k in range(n)]
            block = self._collect(samples, n)
        elif corner:
            o = self.plant.outputs(states, zr[0].copy())
            c = {f: np.array(o[f], dtype=float).reshape(n) for f in CORNER_FIELDS + CORNER_EXTRA}
            c["geometry_model"] = True
            block = {"heave": c["zs"].copy(), "pitch": np.zeros(n), "roll": np.zeros(n)}
            for name in CORNERS:
                block[name] = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in c.items()}
        else:
            o = self.plant.outputs(states, zr)
            block = {f: np.array(o[f], dtype=float).reshape(n) for f in BODY_FIELDS}
            for name in CORNERS:
                src = o["corners"][name.upper()]
                d = {f: np.array(src[f], dtype=float).reshape(n) for f in CORNER_FIELDS + CORNER_EXTRA}
                d["geometry_model"] = bool(src["geometry_model"])
                block[name] = d
            block["sensor_acc"] = {k: np.array(v, dtype=float).reshape(n) for k, v in o["sensors"].items()}
        block["state"] = states
        return block

    # ------------------------------------------------------------------ generic path (any plant object)
    def _step_generic(self, t: np.ndarray, zr: np.ndarray, n: int) -> dict:
        states = np.empty((self.n_states, n))
        samples = []
        x, up = self.x, self._u_prev
        for k in range(n):
            uk = self._input(zr[:, k])
            if up is not None:
                x = advance(self.plant.derivatives, x, up, uk, self.dt, self.substeps)
                if not (np.all(np.isfinite(x)) and float(np.max(np.abs(x))) <= self.max_abs_state):
                    raise self._blown_up(float(t[k]), k, x, zr[:, k])
            states[:, k] = x
            samples.append(self.plant.outputs(x, uk))
            up = uk
        self.x, self._u_prev = x, up
        block = self._collect(samples, n)
        block["state"] = states
        return block

    # ------------------------------------------------------------------ output collection
    def _collect(self, samples: list[dict], n: int) -> dict:
        if self.model == "corner":
            corner = {f: np.array([s[f] for s in samples], dtype=float).reshape(n)
                      for f in CORNER_FIELDS + CORNER_EXTRA}
            corner["geometry_model"] = True
            block = {"heave": corner["zs"].copy(), "pitch": np.zeros(n), "roll": np.zeros(n)}
            for c in CORNERS:
                block[c] = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in corner.items()}
            return block
        return collect_full_vehicle(samples, n)


def collect_full_vehicle(samples: list[dict], n: int) -> dict:
    """Stack per-sample ``FullVehicle.outputs`` dicts into the block layout of ``Simulator.step_block``."""
    first = samples[0] if samples else {}
    block: dict = {f: np.array([s[f] for s in samples], dtype=float).reshape(n) for f in BODY_FIELDS}
    corners = first.get("corners")
    for c in CORNERS:
        key = c.upper() if corners is not None and c.upper() in corners else c
        src = [(s["corners"][key] if corners is not None else s[key]) for s in samples]
        d = {f: np.array([o[f] for o in src], dtype=float).reshape(n) for f in CORNER_FIELDS + CORNER_EXTRA}
        d["geometry_model"] = bool(src[0].get("geometry_model", c in ("fl", "fr"))) if src else c in ("fl", "fr")
        block[c] = d
    key = next((k for k in ("sensor_acc", "sensors", "accelerations") if k in first), None)
    if key is None:
        raise SimulationError("FullVehicle.outputs gives no accelerations at the sensor positions")
    names = list(first[key].keys())
    block["sensor_acc"] = {name: np.array([s[key][name] for s in samples], dtype=float).reshape(n) for name in names}
    return block
