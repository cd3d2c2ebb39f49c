"""One run's configuration, shared by the launcher, the offline runner and the studies: every node's
parameters from one ROS 2 parameter file (run_config), where the shipped config/ and docs/ are
(paths), and the generated parameter reference (cli.param_docs)."""
