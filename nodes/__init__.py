"""The rclpy executables live here, one node per file, each a thin shell over the palpation_ros library."""
