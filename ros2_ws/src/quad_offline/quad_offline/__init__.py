"""The offline runner and the analysis of a run: the graph's kernels in the graph's order in one
compiled loop (closed_loop, experiments), and a run, offline or recorded, into numbers and
pictures (analysis); the commands simulate and analyze in cli."""
