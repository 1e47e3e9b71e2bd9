<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mems_gyro_bench</name>
  <version>0.1.0</version>
  <description>The benchmark of mems_gyro (make bench, BENCHMARKS.md): a bare rclpy ping-pong ceiling, the four-process and composed graphs, the reference engine and compiled kernel, the Monte Carlo ensemble, K gyros, memory and profiles, as ratios measured side by side.</description>
  <!-- catkin_pkg validates this e-mail; an address it rejects makes colcon
       silently treat the package as plain Python (see Makefile, check-ament). -->
  <maintainer email="mems-gyro@example.com">mems_gyro maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>mems_gyro_core</exec_depend>
  <exec_depend>mems_gyro_nodes</exec_depend>
  <exec_depend>mems_gyro_testing</exec_depend>
  <exec_depend>mems_gyro_tools</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- mems_gyro_nodes: the graph's executables and the profiled composed runner;
       mems_gyro_tools: the record executable of the memory case. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
