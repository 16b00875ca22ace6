# expect: workspaces @ 2
workspaces: lab
device: d1
nodes: []
