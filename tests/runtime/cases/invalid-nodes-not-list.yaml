# expect: nodes @ 4
workspace: lab
device: d1
nodes:
  id: e1
