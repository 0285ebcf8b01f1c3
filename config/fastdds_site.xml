<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS at a site of a split graph (`palpation launch` with a site and its peer, docs/sites.md):
     config/fastdds.xml, whose comment says why each setting is there, with its one UDPv4 transport
     on loopback and on the interface this host reaches the peer through, and discovery by unicast to
     this host and to the peer. Fast DDS fills in ${PALPATION_SITE_ADDRESS} (this host's address towards
     the peer) and ${ROS_STATIC_PEERS} (the peer's address), which the launcher sets for a site.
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
      <transport_descriptor>
        <transport_id>udp_site</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
          <address>${PALPATION_SITE_ADDRESS}</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="palpation_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>${PALPATION_SITE_ADDRESS}</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
            <locator>
              <udpv4>
                <address>${ROS_STATIC_PEERS}</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>shm_2s</transport_id>
          <transport_id>udp_site</transport_id>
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
