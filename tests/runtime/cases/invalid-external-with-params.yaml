# expect: nodes[0].params @ 7
workspace: lab
device: d1
nodes:
  - id: driver
    command: ["ros2", "launch", "my_robot", "bringup.launch.py"]
    params: {rate_hz: 10}
