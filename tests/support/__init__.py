"""Test support: real processes and sessions."""
