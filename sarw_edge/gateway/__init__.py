"""The HoloLens gateway: a rosbridge v2 server for headset apps (ROS#),
roslibpy and roslibjs clients.

Layers, from the wire inwards::

    server.py    WebSocketServer: websockets' asyncio server on its own thread
                 (auth, TLS, pings, size limit, plain HTTP); InlineRunner: no sockets
    web.py       HTTP routing, sans I/O: the headset app, config.json,
                 models by hash (GlbCache); glb.py: a stored model as GLB
    payload.py   payloads <-> JSON objects (text or binary frames, CBOR),
                 ASCII-only JSON out, fragments
    ops.py       the rosbridge ops as typed values, parsed strictly
    hub.py       sans-I/O core: topics, subscriptions, events out
    hub_services.py  its services: between clients, the workspace's, remote
    events.py    what the hub reports (TopicRule, Event)
    rostypes.py  message types from rosbags' type stores: checked, filled,
                 rendered per binding (ROS 1 / ROS 2)
    session.py   one client: bounded outbox, subscriptions with throttling
    mapping.py   headsets and routes (topics -> roles), from the device file
    rosmsg.py    ROS messages <-> poses, meshes, images; Unity/ROS axes
    holds.py     holograms a headset moves, claimed on the human's behalf
                 (one manipulation.ClaimClient per connection and human)

the routing between the headsets and the workspace, sans I/O too:

    routing.py   Router: the hub's events and the bus's frames in, effects out
    effects.py   what the routing asks its node to do; keys and headers
    world.py     who each connection is; each headset's world against map
    fanout.py    the coordinator's states as each headset's messages (TF tables)
    workspace_services.py  /sarw/claim, release, list, spawn_hologram, remove_hologram
    offers.py    hand-overs offered to the headsets' humans (/<id>/offers)

and, on the bus (the node's helpers):

    passthrough.py      unmapped topics between gateways (RosMessage)
    remote_services.py  services clients advertise, between gateways
    handover.py         the hub's events queued for the node's thread

The node that wires them to the workspace is :mod:`sarw_edge.kinds.gateway`
(``kind: gateway``): it hands the routing what comes and carries out the
effects it returns; ``deploy/gateway.yaml`` is a device file with it. Between
gateways, unmapped topics travel as RosMessage on ``sarw/<ws>/ros/<topic>`` and
services clients advertise as queries on ``sarw/<ws>/ros_srv/<service>``
(RosServiceCall -> RosServiceResponse, answered when the providing client
answers), so a client of one gateway calls a service a client of another offers.
"""
