from glob import glob

from setuptools import find_packages, setup

package_name = 'vss_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['vss_ros', 'vss_ros.*', 'vss_ros_sim', 'vss_ros_sim.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.json')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'numba', 'pyyaml', 'rosbags',
                      'pyserial', 'cobs', 'matplotlib', 'tqdm', 'foxglove-sdk'],
    zip_safe=True,
    maintainer='vss_ros developers',
    maintainer_email='vss_ros@example.org',
    description='A variable stiffness actuator used as a variable stiffness sensor (ROS 2).',
    license='Apache-2.0',
    tests_require=['pytest', 'hypothesis'],
    entry_points={
        'console_scripts': [
            'vss = vss_ros.apps.cli:main',
            'estimator = vss_ros.nodes.estimator_node:main',
            'svf = vss_ros.nodes.svf_node:main',
            'controller = vss_ros.nodes.controller_node:main',
            'recorder = vss_ros.nodes.recorder_node:main',
            'plant_sim = vss_ros_sim.plant_sim_node:main',
            'bridge = vss_ros.nodes.bridge_node:main',
            'composed = vss_ros.apps.composed:main',
            'view = vss_ros.nodes.view_node:main',
        ],
    },
)
