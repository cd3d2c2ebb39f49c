"""rclpy helpers shared by every node of the graph: parameters from the dataclasses, the lockstep's
stamped inputs, the start/end handshake, counted raw publishers and the process runner.

``lockstep`` and ``handshake`` hold the logic as plain Python (testable without a graph);
``parameters``, ``graph_node`` and ``runner`` are the rclpy side.
"""
