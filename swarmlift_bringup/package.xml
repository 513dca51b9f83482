<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarmlift_bringup</name>
  <version>0.2.0</version>
  <description>The mission launcher of swarmlift: the sim, one process per agent and the recorder in a network of their own, supervised; the nodes started by hand; the in-process run from the command line.</description>
  <maintainer email="swarmlift@example.com">swarmlift maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>payload_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>swarmlift</exec_depend>
  <exec_depend>swarmlift_sandbox</exec_depend>
  <exec_depend>swarmlift_ros</exec_depend>
  <exec_depend>swarmlift_viewer</exec_depend>
  <exec_depend>swarmlift_bags</exec_depend>
  <exec_depend>sim_node</exec_depend>
  <exec_depend>agent_node</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
