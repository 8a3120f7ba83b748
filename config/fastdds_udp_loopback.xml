<?xml version="1.0" encoding="UTF-8" ?>
<!--
  dobc_ros: a Fast DDS participant profile with one transport, UDPv4 on the loopback interface only (no shared memory).

  What for: with one process per node in real time, a participant that joins the graph (a topic echo, a recorder)
  can stall a node process's deliveries for about a third of a second. gdb showed Fast DDS's discovery thread
  holding the participant's PDP mutex while it waits to open the joiner's shared-memory port, and the receive
  threads waiting on that mutex (docs/PERFORMANCE.md, "The cause, in Fast DDS"). Without a shared-memory transport
  that wait cannot happen. Measured (docs/PERFORMANCE.md, "Joiners without shared memory"): 500 Hz, 10 joins per
  40 s run, watchdog trips per run with joiners [21, 6, 0, 9, 0] (one run diverged) with the default transports,
  [0, 2, 0, 0, 0] with this profile; the cost is a slightly slower hop.

  How to use it: the dobc-launch option "transport udp-loopback", or transport:=udp-loopback in the launch file.
  Either sets, for every node process, FASTDDS_DEFAULT_PROFILES_FILE (FASTRTPS_DEFAULT_PROFILES_FILE on Jazzy) to
  this file and ROS_AUTOMATIC_DISCOVERY_RANGE to SUBNET: under LOCALHOST rmw_fastrtps sets its own transports
  (shared memory and UDP) and ignores a profile's.
  The traffic still stays on this machine, because the allowlist below admits 127.0.0.1 only (checked: no packet
  left eth0 during runs with it). A participant with the default settings (a user's topic echo under LOCALHOST)
  still reaches the nodes, over UDP.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="dobc_udp_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
