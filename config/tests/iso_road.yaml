# ISO 8608 class C road at 20 m/s by the paper's shaping filter (Eq 29), independent left/right tracks.
# A ROS 2 parameters file of the rig node: `rig --ros-args --params-file <this file>`;
# also read by rig_sim.rig.description.load_test (session, batch, cli).
rig:
  ros__parameters:
    profile: iso_shaping
    duration: 20.0
    seed: 1
