# an external process beside a node: supervised the same way
workspace: lab
device: robot1
nodes:
  - id: ping
    kind: echo
  - id: driver
    command: ["{python}", "-c", "import time; time.sleep(60)"]
    restart: on-failure
    env: {ROS_DOMAIN_ID: "7"}
