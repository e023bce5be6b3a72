"""Install p2r_ros: the ament_python layout that works with pip, pip -e and colcon alike."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'p2r_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    description='Pose2Room (P2R-Net) for ROS 2 Jazzy: furniture layouts from human pose streams.',
    license='MIT',
    python_requires='>=3.10',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={PACKAGE: ['weights/*.safetensors', 'weights/*.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.py')),
        ('share/' + PACKAGE + '/examples', glob('examples/*.mcap')),
    ],
    install_requires=[
        'setuptools',
        'numpy>=1.26,<3',
        'torch==2.13.0',
        'rosbags>=0.11,<0.12',
        'shapely>=2.0,<3',
        'safetensors>=0.4,<1',
        'tqdm>=4.66,<5',
        'matplotlib>=3.8,<4',
        'PyYAML>=6,<7',
    ],
    extras_require={
        # PyPI builds of ROS 2 Jazzy; a real ROS install provides these itself.
        'ros': [
            'ros-jazzy-rclpy[fastrtps]==7.1.6',
            'ros-jazzy-common-interfaces==5.3.6',
        ],
        'mcap': ['mcap>=1.2,<2', 'mcap-ros2-support>=0.5,<1'],
        'test': ['pytest>=8,<10', 'ruff>=0.6,<1'],
    },
    zip_safe=True,
    maintainer='p2r_ros developers',
    maintainer_email='p2r_ros@example.org',
    entry_points={
        'console_scripts': [
            'p2r = p2r_ros.cli:main',
            'p2r_node = p2r_ros.cli:node_main',
            'p2r_replay = p2r_ros.cli:replay_main',
        ],
    },
)
