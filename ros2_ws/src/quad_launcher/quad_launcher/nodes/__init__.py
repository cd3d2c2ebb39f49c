"""The launcher's rclpy shells: the one-process layout (composed) and the benchmark's bare ring."""
