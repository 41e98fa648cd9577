"""vss_ros: a variable stiffness actuator used as a variable stiffness sensor.

Layers, imports run down: ``apps`` (rclpy applications: ``vss``, the live graph) -> ``nodes``
(thin rclpy wrappers) -> the core, every other module (numpy, scipy, numba; no rclpy, no
``vss_ros_sim``). The simulator ``vss_ros_sim`` builds on the core (plant_sim on ``nodes``).
"""
from vss_ros import kernel_cache

__version__ = '0.1.0'

kernel_cache.register()  # before any kernel of the packages is cached (kernel_cache says why)
