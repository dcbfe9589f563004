"""Random vibration control benchmark (docs/control.md): prints frames per second and the real-time factor of the
random controller, and its convergence on the 4-channel spec; asserts nothing.

Spec: strut-top FL/FR and shock-top RL/RR accelerations, flat 1-30 Hz at 0.001 (m/s^2)^2/Hz with 20 dB/oct
roll-offs to 0.5 and 60 Hz, FL-FR coherence 0.5 (the other pairs as four points of a rigid body allow).
FRF identified on the full vehicle (60 s of random drives). The controller runs ``--frames`` frames of 2048
samples (2.048 s at 1 kHz); its wall time per frame includes synthesis, the limit prediction, the rig chain (servo,
vehicle, sensors), the CPSD estimates and the control update -- everything but the plots and files.
``python bench/bench_random.py [--frames 20]``.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rig_sim.control import identify, random_control, random_spec, spectra
from rig_sim.model.params import load_vehicle
from rig_sim.rig.description import TestSpec

SPEC = """
units: (m/s^2)^2/Hz
channels:
  acc_strut_fl: [[0.5, +20 dB/oct], [1, 0.001], [30, 0.001], [60, -20 dB/oct]]
  acc_strut_fr: [[0.5, +20 dB/oct], [1, 0.001], [30, 0.001], [60, -20 dB/oct]]
  acc_shock_rl: [[0.5, +20 dB/oct], [1, 0.001], [30, 0.001], [60, -20 dB/oct]]
  acc_shock_rr: [[0.5, +20 dB/oct], [1, 0.001], [30, 0.001], [60, -20 dB/oct]]
coherence:
  - [acc_strut_fl, acc_strut_fr, 0.5, 0]
  - [acc_shock_rl, acc_shock_rr, 0.5465, 0]
  - [acc_strut_fl, acc_shock_rl, 0.0191, 0]
  - [acc_strut_fl, acc_shock_rr, 0.0191, 180]
  - [acc_strut_fr, acc_shock_rl, 0.0191, 180]
  - [acc_strut_fr, acc_shock_rr, 0.0191, 0]
"""


def main() -> None:
    frames = int(sys.argv[sys.argv.index("--frames") + 1]) if "--frames" in sys.argv else 20
    work = Path(tempfile.mkdtemp(prefix="bench_random_"))
    (work / "spec.yaml").write_text(SPEC)
    spec = random_spec.load_spec(work / "spec.yaml")
    v = load_vehicle()
    base = TestSpec(profile="drive_file", drive_file="-", sample_period=0.001)
    print(f"load average (1, 5, 15 min): {os.getloadavg()}")
    t0 = time.perf_counter()
    frf, _, _ = identify.identify(v, base, spec.channels, identify.IdentifyConfig(), work)
    print(f"identification: {time.perf_counter() - t0:.2f} s (60 s of random drives)")
    cfg = random_control.RandomConfig(frames=2)
    random_control.run_random(frf, spec, v, base, cfg)  # warm-up: kernels loaded
    cfg = random_control.RandomConfig(frames=frames)
    stamps = [time.perf_counter()]
    res = random_control.run_random(frf, spec, v, base, cfg, log=lambda s: stamps.append(time.perf_counter())
                                    if s.startswith("frame") and "level" in s else None)
    wall = stamps[-1] - stamps[0]
    frame_s = cfg.frame * base.sample_period
    per = np.diff(stamps)
    print(f"{frames} frames of {frame_s:.3f} s: {wall:.2f} s wall -> {frames / wall:.1f} frames/s, "
          f"{frames * frame_s / wall:.1f} x real time (goal >= 10); per frame median {1e3 * np.median(per):.0f} ms, "
          f"max {1e3 * per.max():.0f} ms")
    print("RMS dB error per channel and frame:")
    for k, (lv, e) in enumerate(zip(res.levels_db, res.rms_db)):
        print(f"  frame {k:2d} level {lv:+5.1f} dB: " + " ".join(f"{x:5.2f}" for x in e))
    k = res.converged_frame(1.0)
    coh = spectra.coherence(res.S_resp)[res.plan.lines, 0, 1]
    print(f"every channel <= 1 dB RMS from frame {k}; FL-FR coherence mean {coh.mean():.3f} (spec 0.500), "
          f"max |dev| {np.abs(coh - 0.5).max():.3f}, {100 * np.mean(np.abs(coh - 0.5) <= 0.1):.0f} % of lines "
          f"within 0.1")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
