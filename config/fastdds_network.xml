<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS for a graph that `palpation launch` opens to the network (ROS_AUTOMATIC_DISCOVERY_RANGE=
     SUBNET, where rmw_fastrtps adds no transport): config/fastdds.xml, whose comment says why each
     setting is there, with its UDPv4 transport on every interface and Fast DDS's default, multicast,
     discovery; a new participant announces itself 30 times over its first 3 s, as there. Keep it alike
     config/fastdds.xml. -->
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
        <transport_id>udpv4</transport_id>
        <type>UDPv4</type>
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
          <transport_id>udpv4</transport_id>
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
