<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS at a site of a split graph (palpation launch at a site, docs/sites.md): reliable writers
     announce what they hold every 50 ms (Fast DDS's default: every 3 s), so a reader across a lossy
     link asks for a lost sample while its writer still keeps it. ROS QoS (history, depth,
     reliability, durability) still come from the nodes. -->
<dds>
  <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <data_writer profile_name="site_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
