# Two humans and two robots share the room (scenario team-2h2r): both
# headsets start in their own worlds, offset from map, and the alignment node
# aligns them from both robots' sightings; the two robot agents split the
# holograms between them and the coordinator keeps every claim exclusive.
#
#   sarw-edge up deploy/sim-team.yaml
#
# Heavier than deploy/sim.yaml (13 processes): rates are lower.
workspace: sim-team
device: sim-laptop
zenoh:
  listen: [tcp/127.0.0.1:7447]
nodes:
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
  - id: alignment
    kind: alignment
    params: {camera_mount: [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]}
  - id: vpt
    kind: vpt-worker
    replicas: 1
    params: {objects_hz: 3.0, regions_hz: 0.0, samples: 32}
  - id: agent-r1
    kind: robot-agent
    params: {robot_id: r1, map: team-2h2r, rate_hz: 5.0, move_hz: 5.0, wait_for_start: true}
  - id: agent-r2
    kind: robot-agent
    params: {robot_id: r2, map: team-2h2r, rate_hz: 5.0, move_hz: 5.0, wait_for_start: true}
  - id: gateway
    kind: gateway
    params:
      host: 127.0.0.1
      port: 9090
      headsets:
        - human_id: h1
        - human_id: h2
  - id: headset-h1
    kind: sim-headset
    params: {human_id: h1, scenario: team-2h2r, rate_hz: 10.0}
  - id: headset-h2
    kind: sim-headset
    params: {human_id: h2, scenario: team-2h2r, rate_hz: 10.0}
  - id: human-h1
    kind: sim-human
    params: {human_id: h1, scenario: team-2h2r, rate_hz: 5.0}
  - id: human-h2
    kind: sim-human
    seed: 1
    params: {human_id: h2, scenario: team-2h2r, rate_hz: 5.0}
  - id: base-r1
    kind: sim-robot
    params: {robot_id: r1, scenario: team-2h2r, rate_hz: 10.0, pose_hz: 10.0, camera_hz: 0.0, keypoints_hz: 5.0, camera_mount: [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]}
  - id: base-r2
    kind: sim-robot
    params: {robot_id: r2, scenario: team-2h2r, rate_hz: 10.0, pose_hz: 10.0, camera_hz: 0.0, keypoints_hz: 5.0, camera_mount: [0.10, 0.0, 0.50, 0.0, -0.2, 0.0]}
  - id: referee
    kind: game-referee
    restart: on-failure
    stop_device_on_exit: true
    params: {game: team-2h2r, start_delay_s: 3.0, time_limit_s: 300.0, print_progress: true, finish: true}
