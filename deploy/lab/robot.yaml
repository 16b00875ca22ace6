# The secure lab profile, one robot laptop beside a ROS 2 robot (a TurtleBot 4
# with its OAK-D, or any Nav2 robot with an RGB-D camera; docs/lab.md). Its
# router listens on loopback only (for its own nodes) and connects out to the
# coordinator over TLS; its certificate (CN robot1, role robot) lets it publish
# robot/robot1/... and claim and move holograms, nothing of other robots.
#
#   sarw-edge certs deploy/lab/*.yaml     (once, on the admin machine; copy deploy/lab/certs here)
#   sarw-edge check deploy/lab/*.yaml
#   sarw-edge up deploy/lab/robot.yaml
workspace: lab
device: robot1
role: robot
# Written once, read by every node that has the parameter:
settings:
  robot_id: robot1
  # the camera body's pose on base_link, [x, y, z, roll, pitch, yaw] (m, rad):
  #   ros2 run tf2_ros tf2_echo base_link oakd_rgb_camera_frame
  # (the body frame, x forward and z up, not the *_optical_frame; docs/lab.md)
  camera_mount: [-0.06, 0.0, 0.24, 0.0, 0.0, 0.0]
  # the headsets' kind: the field of view the VPT workers take for each human
  headset: hololens2
zenoh:
  mode: router
  listen: [tcp/127.0.0.1:7448]
  connect: [tls/192.0.2.1:7447]    # the coordinator device
security:
  certs: certs
nodes:
  # ROS 2 <-> the workspace: camera, odometry, localisation and map in; goals to
  # Nav2, holograms, augmented clouds and images and the humans' heads out
  - id: ros2
    kind: ros2-bridge
    env: {ROS_DOMAIN_ID: "0"}        # the robot's domain (TurtleBot 4: 0 unless you set one)
    params:
      namespace: ""                  # a namespaced TurtleBot 4: its namespace, e.g. /robot1
      base: goal_pose                # Nav2's navigator takes goals on goal_pose
      topics:                        # confirm with `ros2 topic list` (docs/lab.md)
        color: oakd/rgb/image_raw
        depth: oakd/stereo/image_raw           # registered to colour (depthai: i_align_depth)
        camera_info: oakd/rgb/camera_info
        cloud: ""                              # off: the robot's nodes do not need it
        odom: odom
        localisation: amcl_pose
        map: map
  # people in the colour images: eyes, nose, ears and neck in pixels
  - id: detector
    kind: human-detector
  # the headsets' worlds aligned to map, from the detector's pixels and the depth images
  - id: alignment
    kind: alignment
    params: {pixel_keypoints: true}
  # what each human sees and at what cost (one worker per core of this laptop)
  - id: vpt
    kind: vpt-worker
  - id: augment-cloud
    kind: augment-cloud
  - id: augment-image
    kind: augment-image
  # the robot's decisions: the room it plans in and the game it plays, both
  # relative to this file: room/ is the paper room, as `sarw-edge sim export paper-1h1r
  # --out deploy/lab/room` wrote it (your room: docs/lab.md)
  - id: agent
    kind: robot-agent
    params: {map: room/paper-1h1r.yaml, game: room/paper-1h1r-game.yaml, wait_for_start: true}
