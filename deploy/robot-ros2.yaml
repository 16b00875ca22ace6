# A robot laptop on a real ROS 2 stack: Nav2 with AMCL (or RTAB-Map) in a
# prebuilt map, an RGB-D camera driver, the base. The ros2-bridge joins it to
# the workspace; the robot's sarw nodes run as in robot.yaml.
#
#   pip install 'sarw-edge[ros2]'            (ROS 2 Kilted wheels, Linux x86_64)
#   sarw-edge up deploy/robot-ros2.yaml
#
# Topics below are the usual names of a Nav2 robot with a RealSense-style
# driver (relative names, under `namespace`). Change a topic under
# `topics:`; an empty string turns that role off. For example:
#   Kinect v2 (kinect2_bridge): color: kinect2/qhd/image_color_rect, depth: kinect2/qhd/image_depth_rect,
#                               camera_info: kinect2/qhd/camera_info, cloud: kinect2/qhd/points
#   RTAB-Map localisation:      localisation: rtabmap/localization_pose
#   a base without Nav2:        base: cmd_vel (a pure-pursuit controller follows the agent's path)
# The camera's pose on the base (TF base_link -> camera optical frame) is
# `camera_mount` here: tf2_msgs is not on PyPI, so the bridge reads no /tf.
# ROS_DOMAIN_ID is the robot's; a launch file of your own can run under
# `sarw-edge up` too, as an external process (see the commented entry).
workspace: lab
device: robot1
zenoh:
  mode: router
  listen: [tcp/127.0.0.1:7448]
  connect: [tcp/127.0.0.1:7447]    # the coordinator device
nodes:
  - id: ros2
    kind: ros2-bridge
    env: {ROS_DOMAIN_ID: "0"}
    params:
      robot_id: robot1
      namespace: ""
      base: goal_pose              # Nav2's navigator takes goals on goal_pose
      stamps: ros                  # ros | offset (a skewed clock, sim time at real speed) | receipt
      camera_mount: [0.10, 0.0, 0.45, 0.0, 0.0, 0.0]   # x y z roll pitch yaw of the camera body on base_link
      topics:
        color: camera/color/image_raw                  # sensor_msgs/Image rgb8 | bgr8 | mono8
        color_compressed: ""                           # or a CompressedImage (jpeg, png) instead
        depth: camera/aligned_depth_to_color/image_raw # 16UC1 (mm) or 32FC1 (m), registered to colour
        camera_info: camera/color/camera_info
        cloud: camera/depth/color/points               # PointCloud2 with x, y, z (rgb optional)
        odom: odom                                     # nav_msgs/Odometry
        localisation: amcl_pose                        # PoseWithCovarianceStamped
        map: map                                       # nav_msgs/OccupancyGrid (map_server, latched)
        goal: goal_pose
        cmd_vel: cmd_vel
        cloud_aug: sarw/cloud_aug                      # out: PointCloud2 with a `hologram` label field
        image_aug: sarw/image_aug
        holograms: sarw/holograms                      # out: MarkerArray (RViz, Foxglove)
        humans: sarw/humans                            # out: <humans>/face_<id> PoseStamped, .../regions OccupancyGrid
        costs: sarw/costs
  - id: vpt
    kind: vpt-worker
  - id: alignment
    kind: alignment
    params: {camera_mount: [0.10, 0.0, 0.45, 0.0, 0.0, 0.0]}
  - id: augment-cloud
    kind: augment-cloud
    params: {robot_id: robot1, camera_mount: [0.10, 0.0, 0.45, 0.0, 0.0, 0.0]}
  - id: augment-image
    kind: augment-image
    params: {robot_id: robot1, camera_mount: [0.10, 0.0, 0.45, 0.0, 0.0, 0.0]}
  - id: agent
    kind: robot-agent
    params: {robot_id: robot1, map_source: topic, game: maps/paper-1h1r-game.yaml}   # plans on the robot's own map
  # - id: bringup                  # your own ROS 2 launch, supervised like a node
  #   command: ["ros2", "launch", "my_robot_bringup", "robot.launch.py"]
  #   env: {ROS_DOMAIN_ID: "0"}
