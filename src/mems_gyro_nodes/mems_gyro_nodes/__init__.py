"""mems_gyro_nodes."""
