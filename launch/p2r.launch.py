"""Launch p2r_node with the packaged parameters (real ROS 2 installs; launch is not on PyPI).

ros2 launch p2r_ros p2r.launch.py poses:=/mocap/poses use_sim_time:=true
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    """p2r_node, its topics remappable and its parameter file replaceable from the command line."""
    default_params = Path(get_package_share_directory('p2r_ros')) / 'config' / 'p2r_node.yaml'
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=str(default_params),
                              description='p2r_node parameter file'),
        DeclareLaunchArgument('poses', default_value='skeleton/poses',
                              description='geometry_msgs/PoseArray input topic'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='follow /clock (bag replay with p2r_replay)'),
        Node(package='p2r_ros', executable='p2r_node', name='p2r_node', output='screen',
             parameters=[LaunchConfiguration('params_file'),
                         {'use_sim_time': LaunchConfiguration('use_sim_time')}],
             remappings=[('skeleton/poses', LaunchConfiguration('poses'))]),
    ])
