"""mems_gyro_core."""
