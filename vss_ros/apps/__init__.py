"""rclpy applications over the core and the nodes: the ``vss`` command (``cli``), the live
graph (``graph``), the nodes in one process (``composed``), live parameters (``param_tool``).
"""
