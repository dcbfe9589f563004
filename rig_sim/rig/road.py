"""ISO 8608 random road profiles: the paper's shaping filter (Eq 29) and the ISO 8608 PSD (harmonic sum by FFT).

Both generators return the four posts' tracks FL, FR, RL, RR on a time grid ``tau`` [s] (time since the road
starts, vehicle at constant ``speed`` v [m/s]): front posts see the road at distance x = v tau, rear posts at
x - wheelbase (delay wheelbase / v); the right track is ``c * left + sqrt(1 - c^2) * independent`` with
``c = coherence`` (correlation coefficient c, magnitude-squared coherence c^2 at every frequency). See
``docs/inputs.md`` for how the two spectra differ.
"""

from __future__ import annotations

import math

import numpy as np

from rig_sim.errors import ParameterError

#: Paper Table 2 (classes A-E), extended to F-H by the ISO 8608 doubling rule (sigma x2, Phi x4 per class).
#: sigma [m]: standard deviation of the road; phi0 [m^3]: PSD Phi(Omega0) at Omega0 = 1 rad/m;
#: the paper uses sigma^2 = 4 Phi(Omega0).
SHAPING_ALPHA = 0.127  # [1/m], paper Table 2, all classes
_CLASS_INDEX = {c: i for i, c in enumerate("ABCDEFGH")}
#: ISO 8608 geometric-mean displacement PSD Gd(n0) at n0 = 0.1 cycles/m [m^3]: 16e-6 * 4**k for class k.
ISO_N0 = 0.1  # [cycles/m]


def shaping_sigma(road_class: str) -> float:
    """Road standard deviation sigma [m] of paper Table 2 (A 2 mm, B 4, C 8, D 16, E 32; F-H doubled on)."""
    return 2e-3 * 2.0 ** _class_index(road_class)


def shaping_phi0(road_class: str) -> float:
    """PSD Phi(Omega0) [m^3] at Omega0 = 1 rad/m of paper Table 2 (A 1e-6, x4 per class); sigma^2 = 4 Phi0."""
    return 1e-6 * 4.0 ** _class_index(road_class)


def iso_gd0(road_class: str) -> float:
    """ISO 8608 Gd(n0) [m^3] at n0 = 0.1 cycles/m (A 16e-6, B 64e-6, C 256e-6, ... H 262144e-6)."""
    return 16e-6 * 4.0 ** _class_index(road_class)


def _class_index(road_class: str) -> int:
    try:
        return _CLASS_INDEX[road_class]
    except KeyError:
        raise ParameterError("road_class", road_class, "one of A..H (ISO 8608)") from None


def _envelope(x: np.ndarray, taper_length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Half-cosine fade-in over distance: w(x) = 0 for x < 0, (1 - cos(pi x / L)) / 2 up to L, then 1.

    Returns w, dw/dx, d2w/dx2.
    """
    w = np.where(x >= 0.0, 1.0, 0.0)
    dw = np.zeros_like(x)
    d2w = np.zeros_like(x)
    if taper_length > 0.0:
        m = (x >= 0.0) & (x < taper_length)
        k = math.pi / taper_length
        w[m] = 0.5 * (1.0 - np.cos(k * x[m]))
        dw[m] = 0.5 * k * np.sin(k * x[m])
        d2w[m] = 0.5 * k * k * np.cos(k * x[m])
    return w, dw, d2w


def _apply_envelope(z, dz, d2z, x, speed, taper_length):
    """Multiply a track (z, dz/dt, d2z/dt2) by the fade-in envelope of distance x(t) = v t (product rule)."""
    w, dw, d2w = _envelope(x, taper_length)
    dw_t = dw * speed
    d2w_t = d2w * speed * speed
    return w * z, dw_t * z + w * dz, d2w_t * z + 2.0 * dw_t * dz + w * d2z


def _post_distance(tau: np.ndarray, speed: float, wheelbase: float) -> np.ndarray:
    """Distance x [m] along the road of each post (4, n) at times tau [s]: FL, FR at v tau, RL, RR at
    v tau - wheelbase."""
    return np.vstack([speed * tau] * 2 + [speed * tau - wheelbase] * 2)


def _right_track(left: np.ndarray, indep: np.ndarray, coherence: float) -> np.ndarray:
    """The right track c left + sqrt(1 - c^2) indep, c = coherence (samples, or harmonic coefficients)."""
    return coherence * left + math.sqrt(max(0.0, 1.0 - coherence * coherence)) * indep


def _sample_ou(times: np.ndarray, lam: float, sigma: float, normals: np.ndarray) -> np.ndarray:
    """Exact samples of the Ornstein-Uhlenbeck process dz/dt = -lam z + w at sorted ``times``.

    Stationary start z0 ~ N(0, sigma^2); z_i = phi_i z_{i-1} + sigma sqrt(1 - phi_i^2) e_i with
    phi_i = exp(-lam (t_i - t_{i-1})) -- the exact AR(1) discretisation, variance sigma^2 preserved for any step.
    """
    dt = np.diff(times)
    phi = np.exp(-lam * dt)
    gain = sigma * np.sqrt(-np.expm1(-2.0 * lam * dt))  # sigma sqrt(1 - phi^2), accurate for small steps
    out = np.empty(times.size)
    z = sigma * float(normals[0])
    out[0] = z
    phi_l = phi.tolist()
    gain_l = gain.tolist()
    e_l = normals[1:].tolist()
    for i in range(times.size - 1):
        z = phi_l[i] * z + gain_l[i] * e_l[i]
        out[i + 1] = z
    return out


def _merge_times(times: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Sorted distinct times (values closer than ``tol`` [s] are one time) and the index of each input in them."""
    order = np.argsort(times, kind="stable")
    st = times[order]
    new = np.empty(st.size, dtype=bool)
    if st.size:
        new[0] = True
        new[1:] = np.diff(st) > tol
    group = np.cumsum(new) - 1
    inverse = np.empty(times.size, dtype=np.int64)
    inverse[order] = group
    return st[new], inverse


def shaping_filter_road(
    tau: np.ndarray,
    road_class: str,
    speed: float,
    wheelbase: float,
    coherence: float,
    rng: np.random.Generator,
    taper_length: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Paper Eq 29 road, ``dzr/dt = -alpha v zr + w(t)``, white noise of intensity 2 alpha v sigma^2.

    zr is then stationary with variance sigma^2 and autocorrelation sigma^2 exp(-alpha v |tau|) (Table 2:
    alpha = 0.127 1/m, sigma per class). Sampled exactly (AR(1), see ``_sample_ou``) at the front times ``tau``
    and at the rear times ``tau - wheelbase / v`` jointly, so the rear track is exactly the front track delayed.
    The process is not differentiable: velocity and acceleration are central finite differences of the sampled
    displacement (``np.gradient``), so they grow with the sample rate -- the servo smooths what the posts do.

    Returns displacement, velocity, acceleration, each (4, n) [m, m/s, m/s^2], posts FL, FR, RL, RR.
    """
    tau = np.asarray(tau, dtype=float)
    sigma = shaping_sigma(road_class)
    lam = SHAPING_ALPHA * speed
    delay = wheelbase / speed
    front = tau[tau >= 0.0]
    rear = tau[tau - delay >= 0.0] - delay
    tol = 1e-9 * (float(tau[1] - tau[0]) if tau.size > 1 else 1.0)
    times, inverse = _merge_times(np.concatenate([front, rear]), tol)
    disp = np.zeros((4, tau.size))
    if times.size == 0:
        return disp, disp.copy(), disp.copy()
    left = _sample_ou(times, lam, sigma, rng.standard_normal(times.size))
    indep = _sample_ou(times, lam, sigma, rng.standard_normal(times.size))
    right = _right_track(left, indep, coherence)
    i_front = inverse[: front.size]
    i_rear = inverse[front.size:]
    m_front = tau >= 0.0
    m_rear = tau - delay >= 0.0
    disp[0, m_front] = left[i_front]
    disp[1, m_front] = right[i_front]
    disp[2, m_rear] = left[i_rear]
    disp[3, m_rear] = right[i_rear]
    dt = float(tau[1] - tau[0]) if tau.size > 1 else 1.0
    vel = np.gradient(disp, dt, axis=1) if tau.size > 1 else np.zeros_like(disp)
    acc = np.gradient(vel, dt, axis=1) if tau.size > 1 else np.zeros_like(disp)
    if taper_length > 0.0:
        disp, vel, acc = _apply_envelope(disp, vel, acc, _post_distance(tau, speed, wheelbase), speed, taper_length)
    return disp, vel, acc


def psd_road(
    tau: np.ndarray,
    road_class: str,
    speed: float,
    wheelbase: float,
    coherence: float,
    rng: np.random.Generator,
    n_min: float = 0.011,
    n_max: float = 2.83,
    taper_length: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ISO 8608 road: one-sided PSD Gd(n) = Gd(n0) (n / n0)^-2, n0 = 0.1 cycles/m, n_min <= n <= n_max.

    Harmonic superposition z(x) = sum_i A_i cos(2 pi n_i x + phi_i), A_i = sqrt(2 Gd(n_i) dn), phases uniform,
    n_i = i / L on the FFT grid of a road of length L >= v * (tau_end + delay) (evaluated by an inverse real FFT,
    exact). Rear tracks are the same harmonics at x - wheelbase (phase shift, exact fractional delay);
    velocity and acceleration are the exact time derivatives of the harmonic sum (x = v t).
    n_max is capped below the spatial Nyquist frequency 1 / (2 v dt).

    Returns displacement, velocity, acceleration, each (4, n), posts FL, FR, RL, RR.
    """
    tau = np.asarray(tau, dtype=float)
    n = tau.size
    dt = float(tau[1] - tau[0]) if n > 1 else 1e-3
    dx = speed * dt
    i0 = int(np.searchsorted(tau, 0.0 - 1e-12 * dt))  # first sample of the road
    n_road = n - i0
    m = 1 << max(4, math.ceil(math.log2(max(n_road, 2) * 1.25 + 16)))  # FFT length, > n_road (no wrap)
    length = m * dx
    freqs = np.arange(m // 2 + 1) / length  # [cycles/m]
    n_hi = min(n_max, 0.5 / dx * (1.0 - 1e-9))
    band = (freqs >= n_min) & (freqs <= n_hi) & (np.arange(freqs.size) > 0) & (np.arange(freqs.size) < m // 2)
    gd = np.zeros_like(freqs)
    gd[band] = iso_gd0(road_class) * (freqs[band] / ISO_N0) ** -2.0
    amp = np.sqrt(2.0 * gd / length)
    phase_left = rng.uniform(0.0, 2.0 * np.pi, freqs.size)
    phase_ind = rng.uniform(0.0, 2.0 * np.pi, freqs.size)
    c_left = amp * np.exp(1j * phase_left)
    c_ind = amp * np.exp(1j * phase_ind)
    c_right = _right_track(c_left, c_ind, coherence)
    omega = 2.0 * np.pi * freqs * speed  # temporal angular frequency of each harmonic [rad/s]
    shift_rear = np.exp(-2j * np.pi * freqs * wheelbase)
    disp = np.zeros((4, n))
    vel = np.zeros((4, n))
    acc = np.zeros((4, n))
    for post, coef in enumerate((c_left, c_right, c_left * shift_rear, c_right * shift_rear)):
        for out, factor in ((disp, 1.0), (vel, 1j * omega), (acc, -(omega**2))):
            spec = coef * factor * (m / 2.0)
            out[post, i0:] = np.fft.irfft(spec, m)[:n_road]
    # also zeroes x < 0 (before the road)
    return _apply_envelope(disp, vel, acc, _post_distance(tau, speed, wheelbase), speed, taper_length)


def shaping_filter_psd(road_class: str, speed: float):
    """Temporal one-sided PSD S(f) [m^2/Hz] of the Eq 29 road: 4 sigma^2 lam / (lam^2 + (2 pi f)^2), lam = alpha v.

    (Its integral over 0..inf is sigma^2; spatially G(n) = 4 sigma^2 alpha / (alpha^2 + (2 pi n)^2) [m^3].)
    """
    sigma2 = shaping_sigma(road_class) ** 2
    lam = SHAPING_ALPHA * speed

    def psd(f: np.ndarray) -> np.ndarray:
        w = 2.0 * np.pi * np.asarray(f, dtype=float)
        return 4.0 * sigma2 * lam / (lam * lam + w * w)

    return psd


def iso_psd_temporal(road_class: str, speed: float, n_min: float = 0.011, n_max: float = 2.83):
    """Temporal one-sided PSD S(f) [m^2/Hz] of the ``iso_psd`` road: Gd(n0) (n / n0)^-2 / v in the band, n = f / v."""
    gd0 = iso_gd0(road_class)

    def psd(f: np.ndarray) -> np.ndarray:
        n = np.asarray(f, dtype=float) / speed
        inside = (n >= n_min) & (n <= n_max)
        return np.where(inside, gd0 * (np.maximum(n, 1e-300) / ISO_N0) ** -2.0 / speed, 0.0)

    return psd
