"""The compiled kernels equal the plain transcription (tests/oracle_models.py) to 1e-12, over random states and
random parameter sets, for the corner and the full vehicle (free, heave-locked, quarter reduction)."""

from __future__ import annotations

import numpy as np
import oracle_models as oracle
import pytest

from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.full_vehicle import FullVehicle
from rig_sim.model.params import CORNERS, KinematicsParams, load_vehicle

VEHICLE = load_vehicle()
TOL = 1e-12


def _close(a: float, b: float, what) -> None:
    assert abs(a - b) <= TOL * max(1.0, abs(b)), (what, a, b)


def _corner_sets(n: int, seed: int):
    rng = np.random.default_rng(seed)
    f = VEHICLE.front
    out = []
    while len(out) < n:
        try:
            p = f.replace(**{k: float(getattr(f, k) * rng.uniform(0.7, 1.3))
                             for k in ("ms", "mu", "ks", "cs", "kt", "A", "B", "C", "alpha")},
                          theta0=float(rng.uniform(-0.3, 0.3)))
        except ValueError:
            continue
        kin = KinematicsParams(top_mount_x=float(rng.uniform(-0.08, 0.08)),
                               static_camber=float(rng.uniform(-0.05, 0.05)))
        out.append((p, kin))
    return out


def _corner_states(rng, n):
    return rng.normal(size=(4, n)) * np.array([[0.03], [0.4], [0.08], [2.0]]), rng.normal(size=n) * 0.03


def test_corner_kernel_equals_oracle_over_random_states_and_parameter_sets():
    rng = np.random.default_rng(11)
    for p, kin in _corner_sets(25, seed=1):
        c = MacphersonCorner(p, kin)
        X, zr = _corner_states(rng, 8)
        for k in range(X.shape[1]):
            xdot, ref = oracle.corner(p, kin, X[:, k], zr[k])
            got = c.derivatives(X[:, k], float(zr[k]))
            for i in range(4):
                _close(got[i], xdot[i], ("xdot", i))
            out = c.outputs(X[:, k], float(zr[k]))
            assert set(out) == set(ref)
            for name, v in ref.items():
                _close(out[name], v, name)


def test_corner_batch_parameters_equal_oracle():
    """A (4, N) evaluation with N stacked parameter sets: column i is set i."""
    from rig_sim.model.params import CornerParams

    sets = [p for p, _ in _corner_sets(12, seed=2)]
    batch = MacphersonCorner(CornerParams.stack(sets), VEHICLE.kinematics)
    X, zr = _corner_states(np.random.default_rng(3), len(sets))
    xd = batch.derivatives(X, zr)
    out = batch.outputs(X, zr)
    for i, p in enumerate(sets):
        ref_xd, ref = oracle.corner(p, VEHICLE.kinematics, X[:, i], zr[i])
        for j in range(4):
            _close(xd[j, i], ref_xd[j], ("xdot", j))
        for name, v in ref.items():
            _close(out[name][i], v, name)


def _vehicles(n: int, seed: int):
    rng = np.random.default_rng(seed)
    v = VEHICLE
    out = []
    for _ in range(n):
        front = v.front.replace(ks=float(v.front.ks * rng.uniform(0.7, 1.3)),
                                cs=float(v.front.cs * rng.uniform(0.7, 1.3)),
                                mu=float(v.front.mu * rng.uniform(0.8, 1.2)))
        rear = v.rear.replace(ks=float(v.rear.ks * rng.uniform(0.7, 1.3)), kt=float(v.rear.kt * rng.uniform(0.8, 1.2)))
        out.append(v.replace(front=front, rear=rear, mass=float(v.mass * rng.uniform(0.9, 1.1)),
                             inertia_pitch=float(v.inertia_pitch * rng.uniform(0.8, 1.2)),
                             inertia_roll=float(v.inertia_roll * rng.uniform(0.8, 1.2)),
                             cg_x=float(v.cg_x * rng.uniform(0.9, 1.1)), cg_y=float(rng.uniform(-0.03, 0.03))))
    return out


@pytest.mark.parametrize("constraint", [None, "heave", "quarter"])
def test_full_vehicle_kernel_equals_oracle_over_random_states_and_parameter_sets(constraint):
    rng = np.random.default_rng(5)
    for veh in _vehicles(6, seed=4):
        fv = FullVehicle(veh, constraint)
        X = rng.normal(size=(14, 6)) * np.array([0.02] * 7 + [0.3] * 7)[:, None]
        U = rng.normal(size=(4, 6)) * 0.02
        got_xd = fv.derivatives(X, U)
        got = fv.outputs(X, U)
        for k in range(X.shape[1]):
            xdot, ref = oracle.vehicle(veh, X[:, k], U[:, k], constraint)
            for i in range(14):
                _close(got_xd[i, k], xdot[i], ("xdot", fv.state_names[i]))
            for f in ("heave", "pitch", "roll", "heave_ddot", "pitch_ddot", "roll_ddot", "heave_sprung_cg",
                      "heave_sprung_cg_ddot"):
                _close(got[f][k], ref[f], f)
            for name in CORNERS:
                for f, v in ref["corners"][name].items():
                    _close(got["corners"][name][f][k], v, (name, f))
            for s, v in ref["sensors"].items():
                _close(got["sensors"][s][k], v, s)
