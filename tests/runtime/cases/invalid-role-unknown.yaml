# expect: role @ 4
workspace: lab
device: d1
role: admin
nodes: []
