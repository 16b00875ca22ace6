# expect: device @ 4
workspace: lab
device: d1
device: d2
nodes: []
