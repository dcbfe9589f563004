"""ROS 2 nodes of rig_sim: thin adapters of the pure core to topics, parameters and services."""
