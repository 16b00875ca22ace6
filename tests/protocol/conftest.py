"""Hypothesis profiles of the protocol tests (used explicitly by their
``@protocol_settings``, so the suite-wide profile of tests/conftest.py stays as
it is): 50 examples a property under CI=true, 150 otherwise."""

from __future__ import annotations

from hypothesis import HealthCheck, settings

settings.register_profile(
    "protocol-ci", max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
settings.register_profile("protocol-dev", max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
