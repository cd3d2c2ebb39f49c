"""quad_mrac."""
