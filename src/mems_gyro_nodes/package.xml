<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mems_gyro_nodes</name>
  <version>0.1.0</version>
  <description>rclpy nodes of the mems_gyro graph: scenario, plant, force_balance, adaptive_addon, a composed all-in-one-process runner, and gyro_sensor (the whole loop on the compiled kernel as a live sensor_msgs/Imu sensor).</description>
  <!-- catkin_pkg validates this e-mail; an address it rejects makes colcon
       silently treat the package as plain Python (see Makefile, check-ament). -->
  <maintainer email="mems-gyro@example.com">mems_gyro maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>mems_gyro_core</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
