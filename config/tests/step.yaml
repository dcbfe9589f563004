# The paper's heave test (Sec 2): all four posts step 12.5 mm -- every value is the TestSpec default
# (rig_sim/rig/description.py); the step rises by the fastest minimum-jerk ramp the actuator limits allow.
# A ROS 2 parameters file of the rig node: `rig --ros-args --params-file <this file>`;
# also read by rig_sim.rig.description.load_test (session, batch, cli).
rig:
  ros__parameters:
    profile: step
