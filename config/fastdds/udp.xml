<?xml version="1.0" encoding="UTF-8"?>
<!-- forklift_nav's Fast DDS profile on a network (ROS_AUTOMATIC_DISCOVERY_RANGE SUBNET, the
     default): UDPv4 only, no shared memory. A Python publish that waits on Fast DDS's shared
     memory holds the GIL, so the node's serial links would stand with it (docs/real_time.md).
     The nodes use it unless FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE
     names another (forklift_nav/ros/transport.py). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>forklift_nav_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="forklift_nav_udp" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>forklift_nav_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
