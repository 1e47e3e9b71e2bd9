<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mems_gyro_core</name>
  <version>0.1.0</version>
  <description>Pure numpy/scipy core of the mems_gyro simulator: MEMS z-axis gyroscope model, discretisation, force-balance compensator, band-pass filter, parameter adaptation (Park and Horowitz 2003), demodulator, analysis and the reference engine. Imports no rclpy.</description>
  <!-- catkin_pkg validates this e-mail; an address it rejects makes colcon
       silently treat the package as plain Python (see Makefile, check-ament). -->
  <maintainer email="mems-gyro@example.com">mems_gyro maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- No ROS package on purpose: mems_gyro_core imports no rclpy.
       Installed with pip (requirements.txt, docker/Dockerfile): numba. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
