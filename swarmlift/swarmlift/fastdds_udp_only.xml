<?xml version="1.0" encoding="UTF-8" ?>
<!-- swarmlift: UDPv4 only (no shared-memory transport, so a SIGKILLed agent leaves no stale
     lock files in /dev/shm). Used inside the loopback-only namespace of swarmlift.isolation. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_transport</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="swarmlift_udp_only" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>udp_transport</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
