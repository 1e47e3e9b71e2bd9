"""mems_gyro_tools."""
