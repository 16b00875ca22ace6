# A device that runs anywhere: two echo nodes that publish counters and count
# each other's. Try it:
#   sarw-edge up deploy/demo.yaml --for 10        (in one terminal)
#   sarw-edge status -w demo                      (in another)
#   sarw-edge inspect 'sarw/demo/ros/**' --count 5
workspace: demo
device: laptop
zenoh:
  listen: [tcp/127.0.0.1:7447]
nodes:
  - id: ping
    kind: echo
    params: {rate_hz: 10}
  - id: pong
    kind: echo
    params: {rate_hz: 5, listen: ping}
