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
zenoh:
  listen: [tcp/127.0.0.1:7447]
nodes:
  # the authoritative hologram table, with the game's six holograms preloaded
  - id: coordinator
    kind: coordinator
    params:
      tick_hz: 50.0
      keepalive_hz: 1.0
      holograms:
        - {id: bottle, model: bottle, position: [2.62, 1.0, 0.9]}
        - {id: roman_tomato, model: roman_tomato, position: [2.0, -2.8, 0.0]}
        - {id: apple, model: apple, position: [-1.5, 2.26, 0.5]}
        - {id: carrot, model: carrot, position: [-2.5, -2.8, 0.0], orientation: [0.0, 0.0, 0.258819, 0.965926]}
        - {id: tomato, model: tomato, position: [-3.1, -0.5, 2.0]}
        - {id: cabbage, model: cabbage, position: [2.2, 3.17, 0.0]}
  # the robot laptop's nodes: alignment of the headset's world to map from the
  # robot's sightings of the human's head, VPT, augmented clouds and images, the agent
  - id: alignment
    kind: alignment
    params: {camera_mount: [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]}
  - id: vpt
    kind: vpt-worker
    replicas: 1
    params: {objects_hz: 5.0, regions_hz: 0.5, resolution: 0.2, samples: 32}
  - id: augment-cloud
    kind: augment-cloud
    params: {robot_id: r1, sample_count: 512, camera_mount: [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]}
  - id: augment-image
    kind: augment-image
    params: {robot_id: r1, sample_count: 1024, camera_mount: [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]}
  - id: agent
    kind: robot-agent     # plans on the robot's own map, from ROS 2
    params: {robot_id: r1, map: paper-1h1r, map_source: topic, rate_hz: 5.0, move_hz: 10.0, wait_for_start: true}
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
      robot_id: r1
      base: goal_pose                                    # Nav2's topic (the simulated navigator takes it)
      camera_mount: [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]   # TF's base_link -> camera, from this file
  # the human detector stays simulated, at the pose the bridge reports
  - id: detector-r1
    kind: sim-robot
    params: {robot_id: r1, scenario: paper-1h1r, motion: bus, rate_hz: 10.0, keypoints_hz: 5.0,
             camera_mount: [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]}
  # the game: starts when the table holds every hologram, ends when all are on the table
  - id: referee
    kind: game-referee
    restart: never
    stop_device_on_exit: true
    params: {game: paper-1h1r, start_delay_s: 3.0, time_limit_s: 300.0, print_progress: true, finish: true}
