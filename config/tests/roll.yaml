# Roll sine: left posts up while right posts go down, 10 mm at 1.5 Hz.
# A ROS 2 parameters file of the rig node: `rig --ros-args --params-file <this file>`;
# also read by rig_sim.rig.description.load_test (session, batch, cli).
rig:
  ros__parameters:
    profile: sine
    mode: roll
    amplitude: 0.01
    frequency: 1.5
    duration: 8.0
