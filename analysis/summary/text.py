"""The one-test summary as plain aligned text for the terminal (no markdown)."""

from __future__ import annotations

from .result import TestSummary

__all__ = ["text_report"]


def text_report(s: TestSummary) -> str:
    """Plain aligned text for the terminal (no markdown)."""
    lines = [f"test {s.test.get('test_id', '?')}: {s.test.get('profile', '?')} / {s.test.get('mode', '?')}, "
             f"{s.samples} samples at {s.sample_rate_hz:g} Hz, status {s.final_state}"]
    if s.fault:
        lines.append(f"  FAULT: {s.fault['reason']}")
    w = max(len(c["channel"]) for c in s.channels) if s.channels else 8
    lines.append(f"  {'channel':<{w}}  {'unit':<8} {'peak':>11} {'RMS':>11} {'crest':>7}")
    for c in s.channels:
        lines.append(f"  {c['channel']:<{w}}  {c['unit']:<8} {c['peak']:11.4g} {c['rms']:11.4g} "
                     f"{c['crest_factor']:7.2f}")
    if s.comfort:
        lines.append(f"  seat a_w (ISO 2631-1 Wk) = {s.comfort['aw_rms_m_s2']:.4g} m/s^2: {s.comfort['band']}")
    for m in s.modes:
        lines.append(f"  mode {m['name']:<18} fn = {m['fn']:7.3f} Hz  zeta = {m['zeta']:.3f}")
    for r in s.tyre:
        lines.append(f"  tyre {r['corner']}: dynamic load RMS {100 * r['rms_ratio']:5.1f} %, peak "
                     f"{100 * r['peak_ratio']:5.1f} % of the static {r['static_n']:.0f} N; off its pad "
                     f"{100 * r['off_pad_share']:.1f} % of the time (longest {1e3 * r['off_pad_longest_s']:.0f} ms)")
    for r in s.step:
        lines.append(f"  step {r['response']:<28} rise {r['rise_time']:7.3f} s  overshoot {100 * r['overshoot']:6.1f} %"
                     f"  settling {r['settling_time']:7.3f} s")
    return "\n".join(lines)
