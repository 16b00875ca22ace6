# The coordinator device: the authoritative hologram table (poses, ownership,
# durable state in SQLite). Other devices connect to this one's endpoint; to
# serve other machines, listen on tcp/0.0.0.0:7447 (or on a tls/ endpoint, its
# certificates in a zenoh config file named by `zenoh: {config: FILE}`).
workspace: lab
device: coordinator
zenoh:
  mode: router
  listen: [tcp/127.0.0.1:7447]
nodes:
  - id: coordinator
    kind: coordinator
    params:
      db: coordinator.sqlite     # relative to the directory sarw-edge up runs in
