# One robot laptop: VPT workers (one per core by default) and the robot's own
# nodes. Its router listens on 7448 and connects to the coordinator device's
# router on 7447, so the robot's nodes see the whole workspace.
workspace: lab
device: robot1
zenoh:
  mode: router
  listen: [tcp/127.0.0.1:7448]
  connect: [tcp/127.0.0.1:7447]
nodes:
  - id: vpt
    kind: vpt-worker            # replicas default to the number of cores: vpt-0, vpt-1, ...
  - id: camera                  # the robot's colour camera through OpenCV (a video file or a
    kind: camera                  #   folder of images, with depth, works the same: docs/people.md)
    params:
      robot_id: robot1
      source: "device:0"
      fps: 15
      width: 640
      height: 480
      intrinsics: [615.0, 615.0, 319.5, 239.5]   # fx fy cx cy of 640 x 480: your camera's calibration
  - id: detector
    kind: human-detector        # BlazePose: people's eyes, nose, ears and neck in pixels, tracked
    params: {robot_id: robot1}
  - id: alignment
    kind: alignment
    params: {pixel_keypoints: true}   # deprojects the detector's pixels with robot1's depth images
  - id: augment-cloud
    kind: augment-cloud
    params: {robot_id: robot1}
  - id: augment-image
    kind: augment-image
    params: {robot_id: robot1}
  # the robot's decisions: it plans on the room's map (a ROS map_server map, as
  # Nav2's map_saver or RTAB-Map write it; maps/paper-1h1r.ply, a room mesh,
  # works too) and plays the game the file names (the drop table, the
  # holograms). Both relative to this file; `sarw-edge check` loads them.
  # These were written by `sarw-edge sim export paper-1h1r --out deploy/maps`.
  - id: agent
    kind: robot-agent
    params: {robot_id: robot1, map: maps/paper-1h1r.yaml, game: maps/paper-1h1r-game.yaml}
