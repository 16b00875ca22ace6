# expect: device @ 2
workspace: lab
nodes: []
