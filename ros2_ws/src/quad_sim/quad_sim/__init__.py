"""quad_sim."""
