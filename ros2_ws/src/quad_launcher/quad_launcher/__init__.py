"""The launcher (scripts/launch.py): the graph's node table and run configuration (graph), ROS
domain leases (domain), child processes (supervisor), the one-process layout (composed, a script
the launcher starts with the venv's python), how a run ended (outcome) and its metrics from the bag
(run_metrics); the commands launch and compare in cli."""
