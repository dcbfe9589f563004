"""Error measures of a replication, per channel (SI units of the channel cancel: all measures are ratios).

- ``in_band``: RMS(error in the control band) / RMS(target in the control band), brick-wall band by FFT over the
  target window;
- ``full_band``: RMS(error) / RMS(target), no filter;
- ``floor``: RMS(target outside the control band) / RMS(target) -- the full-band error a perfect controller in
  that band still leaves (it puts no energy outside the band);
- ``trac``: time response assurance criterion (y_t . y)^2 / ((y_t . y_t)(y . y)), full band and in band;
- ``drive_error``: per post, RMS(BP(found) - BP(true)) / RMS(BP(true)), BP a zero-phase Butterworth band-pass
  (default 0.5-20 Hz, ``bands.bandpass``), with ``edge`` seconds at each end left out (its end transients).

The response measures split the target window's spectrum by FFT (exact: in-band^2 + floor^2 = 1 for the target;
a judged span inside the window is taken after the split);
the record is not periodic, so its end discontinuities leak a little out-of-band error into the band -- the
in-band figure errs on the high side. The drive measure cannot do that: a road drive has far more content
below 0.5 Hz than the drive found in a 0.5 Hz band, and its leakage would swamp the band; a time-domain filter
with the edges left out does not leak.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from rig_sim.control.bands import band_filter, bandpass


def trac(target: np.ndarray, response: np.ndarray) -> np.ndarray:
    """TRAC per row: (a . b)^2 / ((a . a)(b . b)); 1 = same shape and phase (scale-blind); 0 if a row is all zero."""
    a = np.atleast_2d(np.asarray(target, dtype=float))
    b = np.atleast_2d(np.asarray(response, dtype=float))
    num = np.einsum("ij,ij->i", a, b) ** 2
    den = np.einsum("ij,ij->i", a, a) * np.einsum("ij,ij->i", b, b)
    return np.where(den > 0.0, num / np.where(den > 0.0, den, 1.0), 0.0)


@dataclass
class ChannelMetrics:
    """One channel at one iteration: ratios [-] (see the module doc)."""

    channel: str
    in_band: float
    full_band: float
    floor: float
    trac: float
    trac_in_band: float
    rms_target: float  # [channel unit]
    rms_target_in_band: float  # [channel unit]

    def to_dict(self) -> dict:
        """Plain dict."""
        return asdict(self)


def channel_metrics(names, target: np.ndarray, response: np.ndarray, dt: float, band: tuple[float, float],
                    span: slice | None = None) -> list[ChannelMetrics]:
    """Metrics of every channel: ``target`` and ``response`` (n_ch, n) on the target window, ``dt`` [s]. ``span``:
    the samples that are judged (default all); the band split is made on the whole window first, so a span that
    cuts the record mid-motion does not leak its out-of-band error into the band through the cut."""
    yt = np.atleast_2d(np.asarray(target, dtype=float))
    y = np.atleast_2d(np.asarray(response, dtype=float))
    sl = slice(None) if span is None else span
    e = yt - y
    yb, eb = band_filter(yt, dt, band)[:, sl], band_filter(e, dt, band)[:, sl]
    yt, y, e = yt[:, sl], y[:, sl], e[:, sl]

    def ss(x):
        return np.maximum(np.sum(x * x, axis=-1), 1e-300)

    full = np.sqrt(np.sum(e * e, axis=-1) / ss(yt))
    in_band = np.sqrt(np.sum(eb * eb, axis=-1) / ss(yb))
    floor = np.sqrt(np.sum((yt - yb) ** 2, axis=-1) / ss(yt))
    tr = trac(yt, y)
    tr_in = trac(yb, yb - eb)
    rms_t = np.sqrt(np.mean(yt * yt, axis=-1))
    rms_in = np.sqrt(np.mean(yb * yb, axis=-1))
    return [ChannelMetrics(str(c), float(in_band[i]), float(full[i]), float(floor[i]), float(tr[i]), float(tr_in[i]),
                           float(rms_t[i]), float(rms_in[i]))
            for i, c in enumerate(names)]


def drive_error(found: np.ndarray, true: np.ndarray, dt: float, band: tuple[float, float] | None = (0.5, 20.0),
                edge: float = 1.0) -> np.ndarray:
    """Per post: RMS(found - true) / RMS(true), both band-passed over the whole record, then ``edge`` [s] left out at
    each end. ``found``, ``true`` (4, n) [m] on the same time grid."""
    a = bandpass(found, dt, band)
    b = bandpass(true, dt, band)
    k = int(round(edge / dt))
    sl = slice(k, a.shape[-1] - k if k else None)
    d = a[..., sl] - b[..., sl]
    return np.sqrt(np.sum(d * d, axis=-1) / np.maximum(np.sum(b[..., sl] ** 2, axis=-1), 1e-300))


def drive_error_spans(found: np.ndarray, true: np.ndarray, dt: float, band: tuple[float, float] = (0.5, 20.0),
                      spans: tuple[tuple[float, float], ...] = ((0.0, np.inf), (-1.0, np.inf))) -> np.ndarray:
    """Per span and post (n_spans, 4): RMS(BP(found - true)) / RMS(BP(true)) over the span [t0, t1) [s] of the
    record (negative t0: from the end, e.g. (-1, inf) the last second), BP as in ``drive_error`` applied to the
    difference and to the true drive over the whole record. Unlike ``drive_error`` nothing is left out: the
    record's ends count (the filter sees the difference's own odd extension, the same for a drive that is right)."""
    d = bandpass(np.asarray(found) - np.asarray(true), dt, band)
    b = bandpass(true, dt, band)
    n = d.shape[-1]
    out = []
    for t0, t1 in spans:
        i0 = int(round((t0 if t0 >= 0 else n * dt + t0) / dt))
        i1 = n if not np.isfinite(t1) else int(round(t1 / dt))
        sl = slice(max(i0, 0), min(i1, n))
        out.append(np.sqrt(np.sum(d[..., sl] ** 2, axis=-1) / np.maximum(np.sum(b[..., sl] ** 2, axis=-1), 1e-300)))
    return np.array(out)


def scored_drive_errors(found: np.ndarray, true: np.ndarray, dt: float, band: tuple[float, float],
                        score: tuple[float, float], edge: float = 1.0) -> np.ndarray:
    """(3, 4) per post over the scored span ``score`` (t0, t1) [s] of the record: with ``edge`` [s] left out at
    each end of it, the whole span, and its last second (``drive_error_spans``: the band-pass runs over the whole
    record, so a drive error just past the span leaks into its last second -- the figure errs on the high side).
    With the whole record scored, row 0 equals ``drive_error``."""
    t0, t1 = score
    e = min(edge, 0.25 * (t1 - t0))
    return drive_error_spans(found, true, dt, band, ((t0 + e, t1 - e), (t0, t1), (max(t0, t1 - 1.0), t1)))
