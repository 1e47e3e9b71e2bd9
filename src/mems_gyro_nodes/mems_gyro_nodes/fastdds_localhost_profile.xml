<?xml version="1.0" encoding="UTF-8"?>
<!-- mems_gyro nodes on ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (the default): what rmw_fastrtps
     makes of LOCALHOST (no multicast, initial peers 127.0.0.1 over 32 participant ports), less
     its shared-memory transport: every message goes over UDP loopback, so a killed node leaves
     nothing in /dev/shm and its survivors tear down cleanly (mems_gyro_nodes.dds_profile; with
     MEMS_GYRO_DDS_TRANSPORT=shm the nodes keep rmw_fastrtps's transports). The lease and
     heartbeat are those of fastdds_profile.xml. mems_gyro_nodes.dds_profile loads this file,
     with the range set to SYSTEM_DEFAULT (the profile is the range), unless
     FASTDDS_DEFAULT_PROFILES_FILE or ROS_STATIC_PEERS is set. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>mems_gyro_loopback_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="mems_gyro_node_localhost" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>5</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
          <!-- a unicast locator given: no default multicast one is created -->
          <metatrafficUnicastLocatorList><locator/></metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <userTransports><transport_id>mems_gyro_loopback_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="mems_gyro_writer" is_default_profile="true">
      <times>
        <heartbeat_period><sec>0</sec><nanosec>100000000</nanosec></heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
