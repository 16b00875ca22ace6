# The HoloLens gateway device: a rosbridge v2 WebSocket server (port 9090)
# that headset apps built with ROS# (and roslibpy / roslibjs clients) talk to.
# Each headset is bound to a human id; its topics are /<human_id>/... :
#   /<id>/head                      PoseStamped in   -> the human's head pose
#   /<id>/hologram/<hologram_id>    PoseStamped both -> hologram poses (moves are
#                                   claimed on the human's behalf)
#   /<id>/holograms                 TFMessage   both -> all holograms at once
#   /<id>/release                   String      in   -> put a hologram down
#   /<id>/spatial_mesh              Mesh        in   -> the spatial-mapping mesh
#   /<id>/camera/compressed         CompressedImage in
#   /<id>/events                    String      out  -> game events as text
# Services: /sarw/claim, /sarw/release, /sarw/list_holograms. Any other topic
# passes between clients and, over zenoh, between gateways.
# Try it:  sarw-edge up deploy/coordinator.yaml   and   sarw-edge up deploy/gateway.yaml
workspace: lab
device: hololens-gw
zenoh:
  mode: router
  listen: [tcp/127.0.0.1:7449]     # 7447 coordinator, 7448 robot: all three may share a machine
  connect: [tcp/127.0.0.1:7447]    # the coordinator device
nodes:
  - id: gateway
    kind: gateway
    params:
      host: 0.0.0.0                # the headsets reach it over Wi-Fi
      port: 9090
      headsets:
        - human_id: alice          # ROS# standard components: ROS axes (default)
          # token: alice-secret    # this headset's own token: its connection may
          #                        # publish on /alice/... (and unmapped topics) only
        - human_id: bob
          axes: unity              # an app that sends raw Unity values
          time: ros2               # stamps as {sec, nanosec}
      release_after_s: 1.0         # a hologram the app stops moving is put down
      queue_limit: 1000            # per client; the oldest dropped beyond it
      client_queue_bytes: 16777216 # per client; beyond it the client has fallen behind and is closed
      total_queue_bytes: 134217728 # all clients; beyond it the one with the most waiting is closed
      write_timeout_s: 10.0        # a connection whose send buffer does not drain is dropped
      max_message_bytes: 10000000  # one limit: WebSocket frames, fragments, messages between gateways
      max_depth: 64                # deeper nested JSON is refused
      ping_interval_s: 5.0         # notices half-open connections after Wi-Fi drops
      ping_timeout_s: 5.0
      tokens: []                   # e.g. [change-me]: ws://host:9090/?token=change-me
      tls_cert: ""                 # a PEM certificate and key turn on wss://
      tls_key: ""
