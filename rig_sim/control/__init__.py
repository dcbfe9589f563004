"""Time waveform replication (TWR, as MTS RPC "Remote Parameter Control"): find the four post drives that make
the vehicle on the rig reproduce target response time histories.

Steps (``docs/control.md``): ``identify`` -- band-limited random, uncorrelated post drives and the H1 FRF matrix
H(f) (responses x posts) with multiple coherence and condition number; ``inverse`` -- a regularised,
channel-weighted pseudo-inverse H+(f) inside a cosine-edged control band; ``iterate`` -- u0 = H+ y_target,
u_{k+1} = u_k + g H+ (y_target - y_k) with pre-roll, end tapers and actuator-limit scaling, every run the
offline chain ``rig_sim.engine.run.run_test`` of a drive-file test; ``metrics`` -- per channel and iteration
band / full-band error ratios, the target's out-of-band floor, TRAC, and the drive error against a known drive.
"""
