<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access-control policy for the three auv-mpc nodes under one vehicle namespace.
     Generate a keystore and enclaves from it on a real ROS 2 install (see docs/SECURITY.md):
       ros2 security create_keystore keystore
       ros2 security generate_artifacts -k keystore -p docs/sros2/auv_mpc.policy.xml
     Not run here: the DDS library of this workspace's wheels has no security plugins.
     Relative topic names resolve in the profile's namespace (ns: set it to the vehicle's, e.g. /falcon);
     /clock, /diagnostics and the ROS housekeeping topics are absolute. Parameter services and those topics
     are allowed explicitly so `ros2 param` and logging keep working. -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/auv/auv_sim">
      <profiles>
        <profile ns="/" node="auv_sim">
          <topics publish="ALLOW">
            <topic>odom</topic>
            <topic>obstacles</topic>
            <topic>/clock</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>cmd_wrench</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/auv/empc_planner">
      <profiles>
        <profile ns="/" node="empc_planner">
          <topics publish="ALLOW">
            <topic>plan</topic>
            <topic>planner_step</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/clock</topic>
            <topic>odom</topic>
            <topic>obstacles</topic>
            <topic>goal_pose</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/auv/lmpc_tracker">
      <profiles>
        <profile ns="/" node="lmpc_tracker">
          <topics publish="ALLOW">
            <topic>cmd_wrench</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/clock</topic>
            <topic>odom</topic>
            <topic>plan</topic>
            <topic>planner_step</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
