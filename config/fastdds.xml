<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS for every node that `palpation launch` starts, on one host or at a site of a split graph
     (config/fastdds_network.xml when it is opened to the network), through
     FASTRTPS_DEFAULT_PROFILES_FILE; a profile you set yourself wins. docs/performance.md, "A stalled
     recorder", and docs/sites.md give the measurements. ROS QoS (history, depth, reliability,
     durability) still come from the nodes.

     - Shared memory deep enough for a 2 s stall of a reader's process, as the recorder's 2 s reader
       queues assume. Fast DDS's defaults (a 512 KiB segment per sender, 512 messages per receiving
       port) hold 0.14 s of the recorded teleop graph's ~3700 messages/s: a recorder stopped for
       0.5 s lost 198 of the follower's 250 states, one stopped for 1.5 s 649. Both limits bind
       (either one raised alone: 611-717 lost in 1.5 s); with both, 0. A port whose reader has not
       moved for a health check's time is reset, and what it queued is lost: at Fast DDS's 1 s a
       recorder stopped for 1 s lost that second in some runs, so the check waits 2 s.
     - No UDPv4 here: with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (the launcher's default, and at a
       site) rmw_fastrtps appends its own UDPv4 and SHM transports. Fast DDS sends through the first
       transport of each kind and the first opens the ports, so this SHM is the one used; a second
       UDPv4 here doubled the packets over the sites' link (118 357 against 58 196 in 20 s).
     - Reliable writers announce what they hold every 50 ms (Fast DDS's default: every 3 s), so a
       reader across a lossy link asks for a lost sample while its writer still keeps it. -->
<dds>
  <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>shm_2s</transport_id>
        <type>SHM</type>
        <segment_size>8388608</segment_size>
        <port_queue_capacity>8192</port_queue_capacity>
        <healthy_check_timeout_ms>2000</healthy_check_timeout_ms>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="palpation_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>shm_2s</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="palpation_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
