"""Offline runs: ``run_test(spec, vehicle)`` (one test, the very same ActuatorBank/Simulator/SensorModel chain the
live nodes use, block by block) and ``run_batch`` (Monte Carlo over parameter sets of the corner or the full
vehicle, compiled; the same integration loop as the Simulator, rig_sim/engine/kernel.py).

Chain per block: command track -> ``ActuatorBank.step_block`` (servo + limits; a fault ends the test at the
fault sample) -> measured post displacement -> ``Simulator.step_block`` -> ``SensorModel.process``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rig_sim.engine import kernel
from rig_sim.engine.sensors import CHANNELS, SensorModel, ideal_channels
from rig_sim.engine.simulator import BODY_FIELDS, CORNER_EXTRA, CORNER_FIELDS, CORNERS, Simulator
from rig_sim.errors import ParameterError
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


def model_chain(spec: TestSpec, vehicle) -> tuple[Simulator, SensorModel]:
    """The Simulator and SensorModel of a test: what the suspension node builds (the posts are the rig's; no
    servo is discretised here, so a process that only models the vehicle never imports scipy.linalg)."""
    sim = Simulator(vehicle, model=spec.model, dt=spec.sample_period)
    return sim, SensorModel.from_rig(spec.rig(), spec.seed, spec.sample_period)


def make_chain(spec: TestSpec, vehicle) -> tuple[ActuatorBank, Simulator, SensorModel]:
    """The ActuatorBank, Simulator and SensorModel of a test (the rig's posts and :func:`model_chain`)."""
    return (_bank_only(spec)[0], *model_chain(spec, vehicle))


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
    """N parameter sets of one model on one test.

    t (n,) [s]; post (4, n) measured post displacements [m] of set 0 (``posts`` (G, 4, n) and ``post_index``
    (N,) when sets differ in wheelbase, hence in their road inputs); outputs: channel -> (N, n) (corner: the
    ``MacphersonCorner.outputs`` keys; full vehicle: ``FullVehicle.output_names``), only the requested
    channels; state (n_states, N, n) or None (not requested); fault: the actuator fault that truncated the
    test (``ActuatorFault``) or None; faults: set index -> ``BlowUp`` of the sets stopped by a numerical blow-up
    (``on_fault="keep"``; their outputs are 0 from that sample on); bytes_per_set_sample: bytes stored per set
    and sample (8 per channel, 8 per state if stored).
    """

    t: np.ndarray
    post: np.ndarray
    outputs: dict[str, np.ndarray]
    state: np.ndarray | None
    fault: ActuatorFault | None = None
    chunk: int = field(default=256)
    model: str = "corner"
    channels: tuple[str, ...] = ()
    faults: dict = field(default_factory=dict)
    bytes_per_set_sample: int = 0
    posts: np.ndarray | None = None
    post_index: np.ndarray | None = None

    def run_result(self, j: int, spec: TestSpec, sensor_model: SensorModel | None = None,
                   sensors: bool = True) -> RunResult:
        """Set ``j`` as the ``RunResult`` of one test (what ``rig_sim.recording.write_run_bag`` turns into a bag's
        streams): the corner-mode layout of ``Simulator.step_block`` (the one corner in all four slots -- the
        same arrays, not copies; heave = zs [m], pitch = roll = 0 [rad]) and the nine sensor channels of
        ``sensors.ideal_channels`` through the test's ``SensorModel`` (``sensor_model``: one to reuse, reset here;
        ``sensors=False``: none, for a bag without /suspension/sensors). A channel not stored in the batch is an
        empty array (a field not recorded). ``spec``: the test of the run (its ``test_id`` goes into the bag).
        Corner model only (a full-vehicle batch does not keep which corners are geometry corners)."""
        if self.model != "corner":
            raise ParameterError("BatchResult.model", self.model, "'corner' (run_result maps corner batches)")
        n_sets = next(iter(self.outputs.values())).shape[0] if self.outputs else 0
        if not (isinstance(j, (int, np.integer)) and 0 <= j < n_sets):
            raise ParameterError("j", j, f"a set index in [0, {n_sets - 1}]")
        n = self.t.size
        empty = np.empty(0)
        corner: dict = {f: (self.outputs[f][j] if f in self.outputs else empty) for f in CORNER_FIELDS + CORNER_EXTRA}
        corner["geometry_model"] = True
        susp: dict = {"heave": corner["zs"], "pitch": np.zeros(n), "roll": np.zeros(n)}
        for c in CORNERS:
            susp[c] = corner
        chans: dict[str, np.ndarray] = {}
        if sensors:
            sm = sensor_model
            if sm is None:
                sm = SensorModel.from_rig(spec.rig(), spec.seed, spec.sample_period)
            else:
                sm.reset()
            ideal = ideal_channels(susp, "corner")
            chans = sm.process(ideal) if sm.enabled else ideal  # off: the identity, without a further copy
        fault = self.fault
        return RunResult(spec=spec, t=self.t, command=None, actuator={}, suspension=susp, sensors=chans,
                         state=self.state[:, j, :] if self.state is not None else None,
                         status="fault" if fault else "finished", reason=fault.reason if fault else "", fault=fault,
                         blocks=1)


#: refuse a batch whose stored outputs would exceed this many bytes (``max_bytes``) unless told otherwise
MAX_BATCH_BYTES = 2 * 1024**3


def _posts(spec: TestSpec, wheelbase_or_vehicle) -> tuple[np.ndarray, np.ndarray, ActuatorFault | None]:
    """(t, measured post displacement (4, n), fault) of the test through the rig's ActuatorBank (as run_test)."""
    track = command_track(spec, wheelbase_or_vehicle)
    bank, _, _ = _bank_only(spec)
    ab = bank.step_block(track.displacement, track.velocity, track.acceleration)
    return ab.t, np.ascontiguousarray(ab.displacement, dtype=float), ab.fault


def _bank_only(spec: TestSpec) -> tuple[ActuatorBank, None, None]:
    rig = spec.rig()
    return ActuatorBank(ActuatorLimits.from_rig(rig), ServoParams.from_rig(rig, spec.sample_period)), None, None


def _corner_vectors(items: list, vehicle) -> np.ndarray:
    """(N, corner_eqs.N_PARAMS) of CornerParams items (stacked and validated at once) with the vehicle's kinematics
    data (none: each set's default): ``kinematics.corner_vectors``, the one builder the Simulator uses too. Each
    row is derived on its own (scalar code), so it does not depend on N or on the other rows."""
    from rig_sim.model.kinematics import corner_vectors, default_kinematics
    from rig_sim.model.params import CornerParams

    params = CornerParams.stack(items)
    kin = getattr(vehicle, "kinematics", None)
    return corner_vectors(params, kin if kin is not None else default_kinematics(params))


def run_batch(spec: TestSpec, corner_params_batch=None, vehicle=None, chunk: int = 256, *, vehicles=None,
              channels=None, state: bool | None = None, threads: int = 1, on_fault: str = "raise",
              max_bytes: int = MAX_BATCH_BYTES) -> BatchResult:
    """One model over N parameter sets, compiled (``rig_sim.engine.kernel``), driven by the rig's measured posts.

    Corner (the default): ``corner_params_batch`` a list of ``CornerParams`` or one stacked ``CornerParams``
    (fields (N,)); driven by post FL; ``vehicle`` (``VehicleParams`` or a wheelbase [m], default the Logan's) gives
    the road's wheelbase and the kinematics data. Full vehicle: ``vehicles`` a list of ``VehicleParams`` (any
    field may differ per set; sets whose wheelbase differs get their own road inputs).

    ``channels``: the outputs to store (names of ``BatchResult.outputs``); None = all. ``state``: store the
    states too (default: only when ``channels`` is None). Memory: 8 bytes per stored channel (and per state)
    per set and sample; more than ``max_bytes`` is refused with a ParameterError. ``threads``: sets run on
    this many threads in units of ``chunk`` sets. Determinism: a set's result is bit for bit the same whatever
    N, the order of the sets, ``chunk`` and ``threads`` (each set is integrated on its own, the same loop as
    the live Simulator, so a set also equals its ``run_test`` bit for bit).

    A numerical blow-up (non-finite state or |x_i| > 1e3) of a set: ``on_fault="raise"`` raises ``BlowUp``
    for the lowest such set (attributes ``set_index``, ``t``, ``state``, ``sample``); ``"keep"`` returns the
    result with ``faults`` filled. An actuator fault truncates the whole batch at the fault sample (``fault``).
    """
    from rig_sim.engine.simulator import BlowUp
    from rig_sim.model import corner_eqs as ceq

    spec.validate()
    if not (isinstance(chunk, int) and chunk >= 1):
        raise ParameterError("chunk", chunk, "an integer >= 1")
    if not (isinstance(threads, int) and threads >= 1):
        raise ParameterError("threads", threads, "an integer >= 1")
    if on_fault not in ("raise", "keep"):
        raise ParameterError("on_fault", on_fault, "'raise' or 'keep'")
    if vehicles is not None:
        model = "full_vehicle"
        items = list(vehicles)
        if not items:
            raise ParameterError("vehicles", vehicles, "at least one VehicleParams")
        D, names, groups, posts, t, fault = _vehicle_batch(spec, items)
    else:
        model = "corner"
        D, names, groups, posts, t, fault = _corner_batch(spec, corner_params_batch, vehicle)
    n_sets, n = D.shape[0], t.size
    ns = kernel.n_states(model)
    chans, keep_state, per = _stored(names, channels, state, ns, n_sets, n, max_bytes)
    sel = np.array([names.index(c) for c in chans], dtype=np.int64)
    angles = any(c.split(".")[-1] in ceq.ANGLE_OUTPUTS for c in chans)
    Y = np.empty((n_sets, len(chans), n))
    S = np.empty((n_sets, ns, n)) if keep_state else np.empty((1, ns, 1))
    fault_k = np.full(n_sets, -1, dtype=np.int64)
    fault_x = np.zeros((n_sets, ns))
    kmodel = kernel.model_tag(model)
    dt, bound = spec.sample_period, 1e3

    def work(job: tuple[int, int, int]) -> None:
        g, lo, hi = job
        U = np.ascontiguousarray(posts[g, :, :n])
        if model == "corner":  # kernel.LANES sets side by side (SIMD), bit for bit simulate_sets
            kernel.corner_sets(D, U, dt, bound, sel, angles, Y, S, keep_state, lo, hi, fault_k, fault_x)
        else:
            kernel.simulate_sets(kmodel, D, U, dt, 1, bound, sel, angles, Y, S, keep_state, lo, hi, fault_k,
                                 fault_x)

    jobs = _set_ranges(groups, posts.shape[0], n_sets, chunk)
    if threads == 1 or len(jobs) == 1:
        for j in jobs:
            work(j)
    else:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=threads) as ex:
            list(ex.map(work, jobs))
    faults = {int(s_i): BlowUp(model, float(t[int(fault_k[s_i])]), int(fault_k[s_i]), fault_x[s_i].copy(),
                               set_index=int(s_i)) for s_i in np.flatnonzero(fault_k >= 0)}
    if faults and on_fault == "raise":
        raise faults[min(faults)]
    outputs = {c: Y[:, j, :] for j, c in enumerate(chans)}
    st = np.moveaxis(S, 1, 0) if keep_state else None
    multi = posts.shape[0] > 1
    return BatchResult(t=t, post=posts[int(groups[0])], outputs=outputs, state=st, fault=fault, chunk=chunk,
                       model=model, channels=chans, faults=faults, bytes_per_set_sample=per,
                       posts=posts if multi else None, post_index=groups if multi else None)


def _stored(names: tuple[str, ...], channels, state: bool | None, ns: int, n_sets: int, n: int,
            max_bytes: int) -> tuple[tuple[str, ...], bool, int]:
    """(channels stored, states stored, bytes per set-sample) of a batch of ``n_sets`` x ``n`` samples;
    ParameterError for an unknown or repeated channel and for results over ``max_bytes``."""
    chans = tuple(names) if channels is None else tuple(channels)
    unknown = [c for c in chans if c not in names]
    if unknown or len(set(chans)) != len(chans):
        raise ParameterError("channels", unknown or chans, f"distinct names among {list(names)}")
    keep_state = channels is None if state is None else bool(state)
    per = 8 * (len(chans) + (ns if keep_state else 0))
    if n_sets * n * per > max_bytes:
        raise ParameterError("channels", chans, f"at most max_bytes={max_bytes} B of results: {n_sets} sets x {n} "
                             f"samples x {per} B per set-sample = {n_sets * n * per} B; store fewer channels "
                             f"(state=False) or run fewer sets per call")
    return chans, keep_state, per


def _corner_batch(spec: TestSpec, corner_params_batch, vehicle) -> tuple:
    """(D (N, P), output names, road group per set (N,) = 0, posts (1, 4, n), t, fault) of corner sets."""
    from rig_sim.model import corner_eqs as ceq
    from rig_sim.model.params import CornerParams, load_vehicle

    if isinstance(corner_params_batch, CornerParams):
        size = corner_params_batch.batch_size
        items = [corner_params_batch] if size is None else [corner_params_batch.item(i) for i in range(size)]
    else:
        items = list(corner_params_batch) if corner_params_batch is not None else []
    if not items:
        raise ParameterError("corner_params_batch", corner_params_batch, "at least one CornerParams")
    D = _corner_vectors(items, vehicle)
    t, post, fault = _posts(spec, vehicle if vehicle is not None else load_vehicle().wheelbase)
    return D, ceq.OUTPUTS, np.zeros(len(items), dtype=np.int64), post[None], t, fault


def _set_ranges(groups: np.ndarray, n_groups: int, n_sets: int, chunk: int) -> list[tuple[int, int, int]]:
    """(road group, first set, end set) of each unit of work: ``chunk`` sets at most, one road-input group each
    (sets of one group run together: their posts are one array)."""
    ranges = [(a, min(a + chunk, n_sets)) for a in range(0, n_sets, chunk)]
    jobs = []
    for g in range(n_groups):
        idx = np.flatnonzero(groups == g)
        if idx.size == 0:
            continue
        contiguous = idx.size == idx[-1] - idx[0] + 1
        if not contiguous:
            raise ParameterError("vehicles", "wheelbase groups", "sets of equal wheelbase next to each other")
        for a, b in ranges:
            lo, hi = max(a, int(idx[0])), min(b, int(idx[-1]) + 1)
            if lo < hi:
                jobs.append((g, lo, hi))
    return jobs


def _vehicle_batch(spec: TestSpec, items: list) -> tuple:
    """(D (N, P), output names, road group per set (N,), posts (G, 4, n), t, fault) of full-vehicle sets."""
    from rig_sim.model.full_vehicle import FullVehicle

    plants = [FullVehicle(v) for v in items]
    names = plants[0].output_names
    for i, p in enumerate(plants):
        if p.output_names != names:
            raise ParameterError(f"vehicles[{i}].sensors", list(p.sensor_names), f"the sensors of vehicles[0]: "
                                 f"{list(plants[0].sensor_names)}")
    D = np.ascontiguousarray(np.concatenate([p.vector for p in plants], axis=0))
    wbs: list[float] = []
    groups = np.empty(len(items), dtype=np.int64)
    for i, v in enumerate(items):
        if v.wheelbase not in wbs:
            wbs.append(v.wheelbase)
        groups[i] = wbs.index(v.wheelbase)
    runs = [_posts(spec, wb) for wb in wbs]
    n = min(r[0].size for r in runs)
    posts = np.ascontiguousarray(np.stack([r[1][:, :n] for r in runs]))
    fault = next((r[2] for r in runs if r[2] is not None), None)
    return D, names, groups, posts, runs[0][0][:n], fault
