<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS for every node that `palpation launch` starts on this host (config/fastdds_site.xml at a
     site of a split graph, config/fastdds_network.xml when it is opened to the network), through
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
     - Loopback only: one UDPv4 transport, on 127.0.0.1, for discovery and for what shared memory
       does not carry; discovery by unicast to 127.0.0.1 (the domain's first 32 participant ports, as
       rmw_fastrtps does for the LOCALHOST range), no multicast listener. The launcher pairs this
       profile with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT, so rmw_fastrtps leaves the
       transports to it. For LOCALHOST it appends its own UDPv4 on every interface after the
       profile's (rmw_fastrtps_shared_cpp, participant.cpp): a recorded teleop run then had 16 of its
       20 UDP sockets on 0.0.0.0 and 4 on the machine's address; with this profile, 16 of 16 on
       127.0.0.1. Two UDPv4 transports would also send every packet twice: over the sites' link that
       was 118 357 packets against 58 196 in 20 s.
     - Reliable writers announce what they hold every 50 ms (Fast DDS's default: every 3 s), so a
       reader across a lossy link asks for a lost sample while its writer still keeps it.
     - A new participant announces itself 30 times, every 100 ms, over its first 3 s (Fast DDS's
       default: 5 times), then every 3 s as by default. With 5, a recorder started beside the
       launcher's participant saw it only at that one's next 3 s announcement: 2.4-2.8 s from the
       recorder's start to the launcher seeing its subscriptions in 5 of 5 runs, against 0-0.8 s with
       30 (2026-12-24, loaded). A later announcement period (every 0.5 s) also took 0.03-1.0 s, but
       would wake every participant for every other's announcements all the run long. -->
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
      <transport_descriptor>
        <transport_id>udp_loopback</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="palpation_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>30</count>
              <period>
                <sec>0</sec>
                <nanosec>100000000</nanosec>
              </period>
            </initialAnnouncements>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>shm_2s</transport_id>
          <transport_id>udp_loopback</transport_id>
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
