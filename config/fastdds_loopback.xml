<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile that keeps every DDS socket on loopback.

  Used by every test, demo and benchmark of screw_calib (FASTRTPS_DEFAULT_PROFILES_FILE).
  Builtin transports are off; an SHM transport carries local traffic and a UDPv4 transport
  restricted to 127.0.0.1 carries discovery. Peers are found through the unicast initial peer
  127.0.0.1, so no multicast socket is opened on any interface.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>screw_calib_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>screw_calib_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="screw_calib_loopback" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>screw_calib_shm</transport_id>
          <transport_id>screw_calib_udp_loopback</transport_id>
        </userTransports>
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

    <!--
      Reliable writers send a heartbeat every 100 ms instead of Fast DDS's default 3 s, so a
      sample lost on a busy machine is repaired within 0.1 s, and `replay (rate 0)` learns
      that its last messages were acknowledged sooner (measured on the sample bag: final
      acknowledgement wait 2.33 s -> 0.88 s, longest gap at the subscriber 0.33 s -> 0.02 s).
    -->
    <data_writer profile_name="screw_calib_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
