<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarmlift_api</name>
  <version>0.2.0</version>
  <description>The Python front door of swarmlift: load a scenario, change its keys, run it in-process, read a bag, and get the summary, the trajectory as arrays and the figures.</description>
  <maintainer email="swarmlift@example.com">swarmlift maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>swarmlift</exec_depend>
  <exec_depend>swarmlift_ros</exec_depend>
  <exec_depend>swarmlift_bags</exec_depend>
  <exec_depend>swarmlift_plots</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
