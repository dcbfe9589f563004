# Phase-continuous log sweep 0.5 -> 20 Hz, 2 mm (peak post velocity 2 pi 20 Hz * 2 mm = 0.25 m/s).
profile: sweep
amplitude: 0.002
frequency: 0.5
duration: 30.0
