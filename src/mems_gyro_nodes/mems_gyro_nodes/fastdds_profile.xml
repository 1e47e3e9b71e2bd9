<?xml version="1.0" encoding="UTF-8"?>
<!-- mems_gyro nodes: a participant lease of 5 s (a peer on another host that dies is dropped
     within about 5 s; on one host the liveness locks of mems_gyro_nodes.liveness see a death
     within 0.1 s; a lease of 1 s ran out here for live processes starved of CPU) and a short
     heartbeat period (a reliable writer repairs a missed sample within 100 ms). Loaded by
     mems_gyro_nodes.dds_profile unless FASTDDS_DEFAULT_PROFILES_FILE is set. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="mems_gyro_node" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>5</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="mems_gyro_writer" is_default_profile="true">
      <times>
        <heartbeat_period><sec>0</sec><nanosec>100000000</nanosec></heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
