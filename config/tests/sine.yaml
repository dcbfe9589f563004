# Heave sine, 5 mm at 2 Hz (fade-in over RigParameters.taper).
# A ROS 2 parameters file of the rig node: `rig --ros-args --params-file <this file>`;
# also read by rig_sim.rig.description.load_test (session, batch, cli).
rig:
  ros__parameters:
    profile: sine
    amplitude: 0.005
    frequency: 2.0
    duration: 10.0
