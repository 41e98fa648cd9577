"""vss_ros: a variable stiffness actuator used as a variable stiffness sensor.

The modules at this level are the ROS-free core (numpy, scipy, numba); ``vss_ros.nodes``
holds the thin rclpy wrappers.
"""
from vss_ros import kernel_cache

__version__ = '0.1.0'

kernel_cache.register()  # before any kernel of the packages is cached (kernel_cache says why)
