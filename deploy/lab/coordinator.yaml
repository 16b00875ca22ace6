# The secure lab profile, coordinator device (docs/lab.md). Other devices reach
# it over TLS with mutual authentication on the lab network address only; its
# nodes join its router on loopback. Make the certificates first (once, on an
# admin machine), then copy deploy/lab/certs to every machine:
#   sarw-edge certs deploy/lab/*.yaml
#   sarw-edge check deploy/lab/*.yaml        # each file, the set, the access rules
#   sarw-edge up deploy/lab/coordinator.yaml
workspace: lab
device: coordinator
role: coordinator
settings:
  # the game of the lab: the coordinator preloads its holograms, the referee plays it
  game: room/paper-1h1r-game.yaml
zenoh:
  mode: router
  # loopback for this device's nodes; TLS on the lab network address, nothing else
  listen: [tcp/127.0.0.1:7447, tls/192.0.2.1:7447]
security:
  certs: certs                   # deploy/lab/certs: ca.pem, policy.json(.sig), coordinator.pem/.key
nodes:
  - id: coordinator
    kind: coordinator
    params:
      db: coordinator.sqlite     # relative to this file; a fresh journal takes the game's holograms
  # starts the game once every hologram is in place, reports each one collected
  - id: referee
    kind: game-referee
    params: {start_delay_s: 5.0, finish: false}
