# The paper's game (scenario paper-1h1r) with the robot on ROS 2: its
# perception and motion go only through ROS 2 topics. A plain rclpy process
# simulates the TurtleBot2 as its real drivers would (camera images, depth,
# camera info, a point cloud, odometry, a localiser's pose, the map; it takes
# goals on goal_pose as Nav2 does), and the ros2-bridge node joins it to the
# workspace. The human's detection stays the simulation's own (sim-robot with
# motion: bus, at the pose the bridge reports): there are no rendered people,
# and ROS 2 has no standard keypoint message.
#
#   sarw-edge up deploy/sim-ros2.yaml          (needs the ros2 extra)
#
# While it runs, any ROS 2 tool on the same domain (ROS_DOMAIN_ID 42, on this
# host only) sees /sarw/holograms (MarkerArray), /sarw/cloud_aug, /goal_pose ...
workspace: sim-ros2
device: sim-laptop
settings:                        # read by every node that has the parameter
  robot_id: r1
  camera_mount: [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]   # the Kinect tilted up 11.5 deg to see heads
zenoh:
  listen: [tcp/127.0.0.1:7447]
nodes:
  # the authoritative hologram table, with the game's six holograms preloaded
  - id: coordinator
    kind: coordinator
    params:
      tick_hz: 50.0
      keepalive_hz: 1.0
      game: paper-1h1r           # the game's six holograms at their start poses
  # the robot laptop's nodes: alignment of the headset's world to map from the
  # robot's sightings of the human's head, VPT, augmented clouds and images, the agent
  - id: alignment
    kind: alignment
  - id: vpt
    kind: vpt-worker
    replicas: 1
    params: {objects_hz: 5.0, regions_hz: 0.5, resolution: 0.2, samples: 32}
  - id: augment-cloud
    kind: augment-cloud
    params: {sample_count: 512}
  - id: augment-image
    kind: augment-image
    params: {sample_count: 1024}
  - id: agent
    kind: robot-agent     # plans on the robot's own map, from ROS 2
    params: {map: paper-1h1r, map_source: topic, rate_hz: 5.0, move_hz: 10.0, wait_for_start: true}
  # the HoloLens gateway (a rosbridge v2 server): real headset apps may join
  - id: gateway
    kind: gateway
    params:
      host: 127.0.0.1
      port: 9090
      headsets:
        - human_id: h1
  # the simulated human: headset and body
  - id: headset-h1
    kind: sim-headset
    params: {human_id: h1, scenario: paper-1h1r, rate_hz: 10.0, publish_map: false}
  - id: human-h1
    kind: sim-human
    params: {human_id: h1, scenario: paper-1h1r, rate_hz: 10.0}
  # the robot: a ROS 2 TurtleBot (an external process) and the bridge to it
  - id: turtlebot
    command: ["{python}", "-m", "sarw_edge.sim.ros2_turtlebot", "--scenario", "paper-1h1r", "--robot", "r1",
              "--camera-hz", "1", "--mount", "0.10", "0.0", "0.50", "0.0", "-0.2", "0.0"]
    env: {ROS_DOMAIN_ID: "42", ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST}
  - id: ros2
    kind: ros2-bridge
    env: {ROS_DOMAIN_ID: "42", ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST}
    params:
      base: goal_pose                                    # Nav2's topic (the simulated navigator takes it)
  # the human detector stays simulated, at the pose the bridge reports
  - id: detector-r1
    kind: sim-robot
    params: {scenario: paper-1h1r, motion: bus, rate_hz: 10.0, keypoints_hz: 5.0}
  # the game: starts when the table holds every hologram, ends when all are on the table
  - id: referee
    kind: game-referee
    restart: on-failure
    stop_device_on_exit: true
    params: {game: paper-1h1r, start_delay_s: 3.0, time_limit_s: 300.0, print_progress: true, finish: true}
