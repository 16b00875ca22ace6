# expect: nodes[0].params.tls_cert @ 9
workspace: lab
device: gw
nodes:
  - id: gateway
    kind: gateway
    params:
      port: 9090
      tls_cert: valid-minimal.yaml     # a file beside this one, but no certificate
      tls_key: valid-minimal.yaml
