# Play it yourself: the paper's resource-collection game (scenario
# paper-1h1r: six holograms to put on the table) on one laptop with the
# simulated TurtleBot2 and no simulated human. You are the human, p1, in a
# browser:
#
#   sarw-edge up deploy/play.yaml
#
# then open http://127.0.0.1:9090/?human=p1&mesh=room (the referee prints it
# too). The browser's world is the room's (`map`): the page shows the room's
# walls, furniture and table, and publishes the room's mesh as your spatial
# mesh (`mesh=room`) for the VPT worker. The robot sees you where your head
# is, in its camera's field of view and range, behind no wall or furniture,
# as it sees a simulated human; the alignment node aligns your headset from
# those sightings, the VPT worker works out what you can see, and the robot
# agent helps once it has seen you. Games follow one another: when one ends
# the table stays as it is for 10 s, then every hologram goes back to its
# start and the next game begins. Ctrl-C stops it all. While it runs:
#   sarw-edge status -w play
#   sarw-edge inspect 'sarw/play/game/events'
workspace: play
device: play-laptop
settings:                        # read by every node that has the parameter
  robot_id: r1
  camera_mount: [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]   # the Kinect tilted up 11.5 deg to see heads
  game: paper-1h1r               # the coordinator preloads it; the referee and the agent play it
zenoh:
  listen: [tcp/127.0.0.1:7447]
nodes:
  # the authoritative hologram table, the game's six holograms at their start poses
  - id: coordinator
    kind: coordinator
    params: {tick_hz: 50.0, keepalive_hz: 1.0}
  # the robot's nodes: the headset's alignment from its sightings of your head, VPT, the agent
  - id: alignment
    kind: alignment
  - id: vpt
    kind: vpt-worker
    replicas: 1
    params: {objects_hz: 5.0, regions_hz: 0.5, resolution: 0.2, samples: 32}
  - id: agent
    kind: robot-agent
    params: {map: paper-1h1r, rate_hz: 5.0, move_hz: 10.0, wait_for_start: true}
  # the simulated robot's base and sensors; the humans it sees are the headsets whose world is map
  - id: base-r1
    kind: sim-robot
    params:
      scenario: paper-1h1r
      rate_hz: 20.0
      pose_hz: 10.0
      camera_hz: 1.0
      keypoints_hz: 5.0
      humans_from: [head]
  # the gateway: your browser's rosbridge connection, your world the room's
  # (its room's mesh at /room.glb; the game's table from settings.game)
  - id: gateway
    kind: gateway
    params:
      host: 127.0.0.1
      port: 9090
      map: paper-1h1r
      headsets:
        - {human_id: p1, world_frame: map}
  # game after game (games: 0), each reported with who played
  - id: referee
    kind: game-referee
    params:
      games: 0
      between_s: 10.0
      start_delay_s: 3.0
      time_limit_s: 600.0
      print_progress: true
      finish: false
      join_url: http://127.0.0.1:9090/?human=p1&mesh=room
