# every key, with replicas and restart policies
workspace: lab
device: robot-1
zenoh:
  mode: router
  listen: [tcp/0.0.0.0:7450]
  connect: [tcp/192.168.1.20:7447]
  multicast_scouting: false
  cfg: ['transport/link/tx/lease:2000']
  node_mode: peer
supervisor:
  backoff_initial_s: 0.2
  backoff_max_s: 5
  grace_s: 1.5
nodes:
  - id: beat
    kind: echo
    params: {rate_hz: 2.5, listen: "*", finish_after: 0}
    replicas: 3
    restart: on-failure
    env: {SARW_EXAMPLE: "1"}
    health_hz: 2
    seed: 7
  - id: once
    kind: echo
    restart: never
    stop_device_on_exit: true
    params:
      finish_after: 20
