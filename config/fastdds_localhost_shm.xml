<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Host-only Fast DDS profile with shared memory, for live runs at high rates (1 kHz).
  The loopback profile (fastdds_localhost.xml) plus Fast DDS's shared-memory transport, listed
  first: participants on this host exchange data through /dev/shm segments (no socket send or
  receive per message), and everything else (discovery, any peer without shared memory) goes
  over UDPv4 restricted to 127.0.0.1 as in the loopback profile. Nothing leaves the host.
  Select it with "exo run/play/record: network shm", EXO_FASTDDS_PROFILE, or the live bench.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>exo_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>exo_udpv4_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>

  <participant profile_name="exo_loopback_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>exo_shm</transport_id>
        <transport_id>exo_udpv4_loopback</transport_id>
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
      <!-- no defaultUnicastLocatorList: each transport announces its own (a shared-memory
           port, and UDP on 127.0.0.1 only, the one interface the whitelist allows) -->
    </rtps>
  </participant>
</profiles>
