"""The hypothesis settings of the protocol tests (profiles in conftest.py)."""

from __future__ import annotations

import os

from hypothesis import settings

PROFILE = "protocol-ci" if os.environ.get("CI") else "protocol-dev"


def protocol_settings(scale: float = 1.0) -> settings:
    """The area's profile, with ``max_examples`` scaled (at least 5)."""
    base = settings.get_profile(PROFILE)
    return settings(base, max_examples=max(5, int(base.max_examples * scale)))
