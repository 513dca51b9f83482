<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>agent_node</name>
  <version>0.2.0</version>
  <description>One decentralized swarmlift agent: the law of swarmlift.controller on its own topics only.</description>
  <maintainer email="swarmlift@example.com">swarmlift maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>payload_msgs</exec_depend>
  <exec_depend>swarmlift</exec_depend>
  <exec_depend>swarmlift_sandbox</exec_depend>
  <exec_depend>swarmlift_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
