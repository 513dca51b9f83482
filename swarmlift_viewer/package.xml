<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarmlift_viewer</name>
  <version>0.2.0</version>
  <description>The live view of swarmlift: a Foxglove WebSocket server fed by the recorder or the replay, and the Foxglove layout (share/swarmlift_viewer/foxglove).</description>
  <maintainer email="swarmlift@example.com">swarmlift maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>payload_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>swarmlift_sandbox</exec_depend>
  <exec_depend>swarmlift_ros</exec_depend>
  <!-- foxglove-sdk, pinned in requirements.lock (it has no rosdep key) -->
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
