# the least a device file needs
workspace: lab
device: d1
nodes:
  - id: e1
    kind: echo
