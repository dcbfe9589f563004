"""Launch rig + suspension + recorder on a system ROS 2 Jazzy install (``ros2 launch rig_sim rig_session.launch.py``).

Not tested here (``launch`` is not available from PyPI); the tested equivalent is the ``session`` executable.
Arguments: ``test`` (a params file from share/rig_sim/config/tests), ``bag`` (output directory).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    test = LaunchConfiguration("test")
    bag = LaunchConfiguration("bag")
    default_test = PathJoinSubstitution([FindPackageShare("rig_sim"), "config", "tests", "step.yaml"])
    return LaunchDescription([
        DeclareLaunchArgument("test", default_value=default_test, description="rig parameters file"),
        DeclareLaunchArgument("bag", default_value="bags/session", description="bag directory to create"),
        Node(package="rig_sim", executable="suspension", name="suspension",
             parameters=[{"exit_on_finish": True}]),
        Node(package="rig_sim", executable="recorder", name="recorder",
             parameters=[{"output": bag, "stop_on_finish": True}]),
        Node(package="rig_sim", executable="rig", name="rig",
             parameters=[test, {"autostart": True, "exit_on_finish": True,
                                "consumers": ["suspension", "recorder"]}]),
    ])
