"""Offline analysis of rig_sim runs: bag reader, metrics, statistics, figures, reports."""
