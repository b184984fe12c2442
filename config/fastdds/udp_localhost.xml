<?xml version="1.0" encoding="UTF-8"?>
<!-- forklift_nav's Fast DDS profile on this machine only (ROS_AUTOMATIC_DISCOVERY_RANGE
     LOCALHOST): UDPv4 on the loopback, discovery by unicast to 127.0.0.1, no multicast and no
     shared memory. rmw_fastrtps itself would add shared memory under LOCALHOST
     (rmw_fastrtps_shared_cpp/src/participant.cpp), so the nodes ask rmw for SYSTEM_DEFAULT and
     this profile keeps them on the loopback instead (forklift_nav/ros/transport.py). Up to
     maxInitialPeersRange participants are found, as rmw's own LOCALHOST finds 32. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>forklift_nav_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="forklift_nav_localhost" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>forklift_nav_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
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
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
