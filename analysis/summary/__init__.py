"""One-page summary of one rig test, from its bag alone: ``python -m analysis summary BAG [-o DIR]``.

Writes into DIR (default ``<BAG>_summary`` next to the bag):

- ``summary.html``: one self-contained page (figures embedded as PNG data URIs, no external resource): the test
  description and rig parameters, the status history with the fault and its reason, per channel peak / RMS /
  crest factor with units, Welch PSDs, transmissibility |H1| post -> body (acc_cg, acc_seat), post -> hub,
  post -> strut top (and post RL -> rear shock top) with phase and coherence and the body / wheel-hop resonances
  marked, the ISO 2631-1 Wk-weighted seat RMS with its comfort band, and for steps the rise time, overshoot and
  settling time against the commanded value;
- the same figures as ``*.png``; ``summary.json`` (every number); ``psd.csv`` and ``transmissibility.csv``
  (the spectra).

One job per module: :mod:`.compute` (the numbers), :mod:`.result` (what they are held in), :mod:`.figures`,
:mod:`.page` (the HTML), :mod:`.text` (the terminal lines), :mod:`.write` (the files and the command).
"""

from .compute import CHANNEL_GROUPS, PATHS, summarize
from .result import TestSummary
from .write import cmd_summary, default_output, main, run_after_test, save_summary, write_summary

__all__ = ["CHANNEL_GROUPS", "PATHS", "TestSummary", "cmd_summary", "default_output", "main", "run_after_test",
           "save_summary", "summarize", "write_summary"]
