<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS at a site of a split graph (`palpation launch` with a site and its peer, docs/sites.md):
     the shared memory and the 50 ms heartbeats of config/fastdds.xml (its comment says why), and no
     UDPv4 of its own: the launcher sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ROS_STATIC_PEERS
     to the peer, and rmw_fastrtps adds its UDPv4 transport, on every interface. A site profile bound to
     loopback and the link's address alone (a UDPv4 transport with an interface list, unicast discovery
     to this host and the peer) was tried on 2026-12-23: it lost 580-690 of the follower's states to the
     robot's own recorder around a 1 s link outage (tests/test_two_sites.py, 3 runs of 4;
     0 in the one run with this profile), so a site still listens on every interface of its host.
     A new participant announces itself 30 times over its first 3 s, as in config/fastdds.xml.
     Keep it alike config/fastdds.xml. -->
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
        </builtin>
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
