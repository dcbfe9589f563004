# Phase-continuous log sweep 0.5 -> 20 Hz, 2 mm (peak post velocity 2 pi 20 Hz * 2 mm = 0.25 m/s).
# A ROS 2 parameters file of the rig node: `rig --ros-args --params-file <this file>`;
# also read by rig_sim.rig.description.load_test (session, batch, cli).
rig:
  ros__parameters:
    profile: sweep
    amplitude: 0.002
    frequency: 0.5
    duration: 30.0
