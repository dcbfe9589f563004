"""The DAQ: the nine channels of ``SensorFrame.msg`` from the model outputs, plus an optional sensor model.

Ideal channels (``ideal_channels``): accelerations vertical, + up, gravity removed (the model's coordinates are
measured from static equilibrium, so its accelerations already are); displacements are the string pots'
relative displacement d (sprung minus unsprung) of the front corners.

``SensorModel`` (off by default): measured = LPF(ideal + bias + noise), white Gaussian noise drawn per sample
from ``default_rng(seed)`` (sample-major, so the draws do not depend on the block split), low-pass a digital
Butterworth of order 1 or 2 (bilinear transform) whose state is carried across blocks and starts at rest at
the bias.
"""

from __future__ import annotations

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.layout import ACC_CHANNELS, BODY_ACC_CHANNELS, DISP_CHANNELS
from rig_sim.layout import SENSOR_CHANNELS as CHANNELS
from rig_sim.rig.description import RigParameters

#: the corner model's output each channel reads (model="corner", identical corners): the body accelerometers the
#: sprung acceleration, the hub the unsprung one, the string pots the relative displacement d of their corner
CORNER_SOURCES: dict[str, str] = {c: "zs_ddot" if c in BODY_ACC_CHANNELS else "zu_ddot" if c in ACC_CHANNELS else "d"
                                  for c in CHANNELS}


class SensorModel:
    """Noise [std], bias and anti-alias low-pass of the nine channels, incremental over blocks.

    ``noise_acc`` [m/s^2], ``noise_disp`` [m], ``bias_acc`` [m/s^2], ``bias_disp`` [m], ``lowpass`` [Hz]
    (0: off), ``order`` 1 or 2, ``seed``, ``sample_period`` [s]. All zero: the ideal channels pass unchanged.
    """

    def __init__(self, noise_acc: float = 0.0, noise_disp: float = 0.0, bias_acc: float = 0.0, bias_disp: float = 0.0,
                 lowpass: float = 0.0, order: int = 2, seed: int = 0, sample_period: float = 0.001) -> None:
        if lowpass and lowpass >= 0.5 / sample_period:
            raise ParameterError("sensor_lowpass", lowpass, f"< Nyquist {0.5 / sample_period} Hz")
        if order not in (1, 2):
            raise ParameterError("sensor_lowpass_order", order, "1 or 2")
        self.noise = np.array([noise_acc] * 7 + [noise_disp] * 2)
        self.bias = np.array([bias_acc] * 7 + [bias_disp] * 2)
        self.lowpass = float(lowpass)
        self.seed = int(seed)
        self.enabled = bool(np.any(self.noise) or np.any(self.bias) or self.lowpass > 0.0)
        if self.lowpass > 0.0:
            from scipy import signal  # imported when a low-pass is on: ~0.9 s of start-up per campaign worker

            self._b, self._a = signal.butter(order, self.lowpass, fs=1.0 / sample_period)
        self.reset()

    @classmethod
    def from_rig(cls, rig: RigParameters, test_seed: int, sample_period: float) -> SensorModel:
        """From the ``sensor_*`` rig parameters (``sensor_seed`` -1: the test seed + 1)."""
        seed = rig.sensor_seed if rig.sensor_seed >= 0 else test_seed + 1
        return cls(rig.sensor_noise_acc, rig.sensor_noise_disp, rig.sensor_bias_acc, rig.sensor_bias_disp,
                   rig.sensor_lowpass, rig.sensor_lowpass_order, seed, sample_period)

    def reset(self) -> None:
        """Back to the start of a test: fresh noise stream, filters at rest at the bias."""
        self._rng = np.random.default_rng(self.seed)
        if self.lowpass > 0.0:
            from scipy import signal

            zi = signal.lfilter_zi(self._b, self._a)
            self._zi = [zi * b for b in self.bias]

    def process(self, channels: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The measured channels of one block (dict name -> (n,)); identity when the model is off."""
        if not self.enabled:
            return {c: np.asarray(channels[c], dtype=float).copy() for c in CHANNELS}
        n = np.asarray(channels[CHANNELS[0]]).size
        noise = self._rng.standard_normal((n, len(CHANNELS))).T if np.any(self.noise) else np.zeros((9, n))
        out = {}
        if self.lowpass > 0.0:
            from scipy import signal
        for i, c in enumerate(CHANNELS):
            x = np.asarray(channels[c], dtype=float) + self.bias[i] + self.noise[i] * noise[i]
            if self.lowpass > 0.0:
                x, self._zi[i] = signal.lfilter(self._b, self._a, x, zi=self._zi[i])
            out[c] = x
        return out


def ideal_channels(block: dict, model: str) -> dict[str, np.ndarray]:
    """The nine channels of a simulator output block (see ``Simulator.step_block``).

    full_vehicle: the model's nine sensor outputs (``FullVehicle.outputs()["sensors"]``, collected in
    ``block["sensor_acc"]``: accelerations at the sensor positions, the FL hub's unsprung acceleration, the
    FL/FR relative displacement d). corner: every body accelerometer reads the
    corner's sprung acceleration zs_ddot, the hub its zu_ddot, both string pots its d (identical corners).
    """
    fl = block["fl"]
    if model != "corner":
        acc = block["sensor_acc"]
        missing = [c for c in CHANNELS if c not in acc]
        if missing:
            raise ParameterError("vehicle.sensors", missing, f"every SensorFrame channel: {list(CHANNELS)}")
        return {c: np.asarray(acc[c], dtype=float).copy() for c in CHANNELS}
    # a string pot reads its own corner (the suffix of its name), every accelerometer the one corner FL
    return {c: (block[c.rsplit("_", 1)[1]] if c in DISP_CHANNELS else fl)[CORNER_SOURCES[c]].copy() for c in CHANNELS}
