"""quad_msgs_py."""
