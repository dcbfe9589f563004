<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of every rig_sim process (rig_sim.nodes.nodeutil.use_dds_profile points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless you chose a profile file yourself; README "DDS discovery").

  Why: a participant that is already running answers a new participant's first announcement at once,
  and only once. That answer often arrives before the new participant can take it (measured here with a
  loopback capture: Fast DDS 2.14.5, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, UDP and shared memory alike),
  so the two only meet at the old participant's next periodic announcement: Fast DDS's default period
  is 3 s. For those seconds neither side sees the other's readers or writers, and a process that ends in
  that window (a player, a suspension at the end of a short test) takes its data with it.
  With announcements every 0.25 s the gap closes within 0.25 s (tests/test_nodes_discovery.py).

  Only the announcement period is set: transports, initial peers and the discovery range stay as
  ROS_AUTOMATIC_DISCOVERY_RANGE makes them (loopback only with LOCALHOST).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="rig_sim_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>250000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
