<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of every rig_sim process (rig_sim.nodes.nodeutil.use_dds_profile points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless you chose a profile file yourself; README "DDS discovery").
  Measured with Fast DDS 2.14.5 / rmw_fastrtps_cpp (Jazzy), ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, 2 cores.

  1. leaseAnnouncement 0.25 s (participant announcements; Fast DDS default 3 s). A participant that is already
     running answers a new participant's first announcement at once, and only once; that answer is often lost
     (loopback capture), so the two only met at the next periodic announcement, up to 3 s later. Now within 0.25 s
     (tests/test_nodes_discovery.py, the "idle one" test).

  2. A shared-memory transport with an 8 MiB segment (Fast DDS default 512 KiB). Everything a participant sends to
     another process on this machine goes through its one segment; a burst bigger than the segment (a late joiner
     asking for the transient-local history of a stream: up to 1000 blocks of 10-24 kB; a player replaying a bag as
     fast as it can) overwrites buffers the readers have not taken yet ("Buffer is being invalidated, segment_size may
     be insufficient" with Fast DDS warnings on), and those samples are lost on the wire until a heartbeat (3.) makes
     the reader ask again. 8 MiB holds 17-40 s of one stream's blocks at the default 20 blocks/s (512 KiB: 1-2 s).
     rmw_fastrtps adds its own 512 KiB one under LOCALHOST; this one is listed first and carries the traffic
     (measured: 1 overflow warning in 20 late joins instead of 2361). Cost: ~8 MB more resident memory per
     process; CPU unchanged within noise.

  3. Writer heartbeat period 0.1 s (Fast DDS default 3 s). A reliable reader repairs a lost sample only after a
     heartbeat from its writer. A stream sends one with every sample, but a latched topic (/rig/test, published
     once) only periodically: its lost sample came 3 s late (a restarted suspension got its first blocks 2.6-3.0 s
     before the test description in 3 of 20 late joins). Heartbeats are only sent while a sample is unacknowledged,
     so an idle or fully acknowledged writer sends none.

  Transports, initial peers and the discovery range otherwise stay as ROS_AUTOMATIC_DISCOVERY_RANGE makes them
  (loopback only with LOCALHOST): UDP and rmw's own shared memory transport are still there.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rig_sim_shm</transport_id>
        <type>SHM</type>
        <segment_size>8388608</segment_size>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="rig_sim_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>rig_sim_shm</transport_id>
        </userTransports>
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
    <data_writer profile_name="rig_sim_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
