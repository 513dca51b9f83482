<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarmlift_bringup</name>
  <version>0.2.0</version>
  <description>Bringup and tools of swarmlift: the launcher, recorder, replay, bag tools, plots, the in-process runner and the chaos test.</description>
  <maintainer email="swarmlift@example.com">swarmlift maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>payload_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>swarmlift</exec_depend>
  <exec_depend>swarmlift_ros</exec_depend>
  <exec_depend>sim_node</exec_depend>
  <exec_depend>agent_node</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- campaigns (swarmlift_bringup.campaign); pinned in requirements.lock -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <!-- the live view (swarmlift_bringup.viewer): foxglove-sdk, pinned in requirements.lock (it
       has no rosdep key) -->
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
