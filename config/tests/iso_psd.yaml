# ISO 8608 class C road at 20 m/s from the ISO PSD Gd(n) = Gd(n0) (n/n0)^-2 (harmonic superposition).
# A ROS 2 parameters file of the rig node: `rig --ros-args --params-file <this file>`;
# also read by rig_sim.rig.description.load_test (session, batch, cli).
rig:
  ros__parameters:
    profile: iso_psd
    duration: 20.0
    seed: 1
