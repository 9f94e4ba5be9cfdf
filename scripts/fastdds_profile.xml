<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS defaults for the suite's processes (scripts/ros_env.sh sets FASTRTPS_DEFAULT_PROFILES_FILE to
  this file unless it is already set). Everything not named here keeps Fast DDS's and rmw_fastrtps's
  defaults (ROS_AUTOMATIC_DISCOVERY_RANGE, transports, QoS).

  leaseAnnouncement 0.25 s instead of 3 s: a participant's periodic discovery announcement. With
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a participant that starts after the others' initial burst of
  announcements (5 x 100 ms) often learns of them only at their next periodic one: one node in two
  mission start-ups appeared on the graph 1.8-2.9 s after it was created (docs/PERFORMANCE.md, "Start-up").
  The cost is ~20 more discovery datagrams per second per participant on the loopback.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="auv_mpc_default" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
