"""sarw-edge: a Zenoh edge runtime for shared augmented-reality workspaces (HRI)."""

__version__ = "0.1.0"
