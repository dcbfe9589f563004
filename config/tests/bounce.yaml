# The paper's bounce pulse (Sec 3.2, Fig 7): one raised-cosine pulse of 12.5 mm at 0.2 Hz on all posts.
# A ROS 2 parameters file of the rig node: `rig --ros-args --params-file <this file>`;
# also read by rig_sim.rig.description.load_test (session, batch, cli).
rig:
  ros__parameters:
    profile: bounce
    frequency: 0.2
    duration: 8.0
