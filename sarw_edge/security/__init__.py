"""Certified devices and a default-deny bus: the workspace CA and device
certificates (:mod:`.certs`), the access rules computed from the node kinds'
declarations (:mod:`.policy`) and the zenoh settings that enforce them
(:mod:`.profile`)."""
