<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarmlift_sandbox</name>
  <version>0.2.0</version>
  <description>The process and network sandbox of swarmlift: private network namespaces, emulated hosts, shared networks for nodes started by hand, process guards and child processes, the run folder, and the run secret that seals messages. No rclpy.</description>
  <maintainer email="swarmlift@example.com">swarmlift maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>swarmlift</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
