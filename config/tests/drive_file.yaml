# Replay of a drive file (CSV t, fl, fr, rl, rr in s and m; relative path = relative to this file).
# A ROS 2 parameters file of the rig node: `rig --ros-args --params-file <this file>`;
# also read by rig_sim.rig.description.load_test (session, batch, cli).
rig:
  ros__parameters:
    profile: drive_file
    drive_file: drives/example.csv
    duration: 4.0
