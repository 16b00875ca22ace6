# The whole shared AR workspace on one laptop, simulated: the paper's
# resource-collection game (scenario paper-1h1r: one human with a HoloLens 1,
# one TurtleBot2 with a Kinect v2, six holograms to put on the table), played
# once in real time over real processes and Zenoh:
#
#   sarw-edge up deploy/sim.yaml
#
# It prints each hologram collected (by whom, when) and a summary, then the
# referee finishes and the device stops (its stop_device_on_exit). A game
# takes about one to two minutes of wall time; `time_limit_s` caps it at
# 5 minutes. Rates are low enough for a 2-core machine. While it runs:
#   sarw-edge status -w sim
#   sarw-edge inspect 'sarw/sim/game/events'
#   a rosbridge client (roslibpy, ROS#) on ws://127.0.0.1:9090 sees /h1/holograms
# The same nodes run the batch study under the lockstep driver:
#   sarw-edge sim study --trials 10 --seed 0 --out runs/study
workspace: sim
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
    kind: robot-agent
    params: {map: paper-1h1r, rate_hz: 5.0, move_hz: 10.0, wait_for_start: true}
  # the HoloLens gateway (a rosbridge v2 server): real headset apps may join
  - id: gateway
    kind: gateway
    params:
      host: 127.0.0.1
      port: 9090
      headsets:
        - human_id: h1
  # the simulated devices: the human's headset and body, the robot's base and sensors
  - id: headset-h1
    kind: sim-headset
    params: {human_id: h1, scenario: paper-1h1r, rate_hz: 10.0, publish_map: false}
  - id: human-h1
    kind: sim-human
    params: {human_id: h1, scenario: paper-1h1r, rate_hz: 10.0}
  - id: base-r1
    kind: sim-robot
    params:
      scenario: paper-1h1r
      rate_hz: 20.0
      pose_hz: 10.0
      camera_hz: 1.0
      keypoints_hz: 5.0
  # the game: starts when the table holds every hologram, ends when all are on the table
  - id: referee
    kind: game-referee
    restart: on-failure
    stop_device_on_exit: true
    params: {game: paper-1h1r, start_delay_s: 3.0, time_limit_s: 300.0, print_progress: true, finish: true}
  # a live Foxglove view of the game (what `sarw-edge view -w sim` runs alone):
  # open Foxglove at ws://127.0.0.1:8765; loopback only unless host says otherwise
  # - id: view
  #   kind: view
  #   params: {host: 127.0.0.1, port: 8765}
  # the game into an MCAP file (what `sarw-edge record -w sim -o runs/sim.mcap` runs alone)
  # - id: record
  #   kind: record
  #   params: {output: runs/sim.mcap, compression: zstd}
