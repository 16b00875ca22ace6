# expect: device @ 3
workspace: lab
device: "robot 1"
nodes: []
