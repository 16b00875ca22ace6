"""Data shipped with sarw-edge: hologram models and game scenarios."""
