"""One configuration of the scale harness, checked when it is made.

Rates are a live deployment's (the study's are lower to run fast): the VPT
budget is 10 updates per second per human, a HoloLens app sends its head
pose at 30 Hz, robots carry at 10 Hz. ``profile``:

* ``full``: every node of a deployment (the coordinator, VPT workers, one
  gateway per ``per_gateway`` headsets with the headset apps on them, each
  robot's agent and base, each human, the referee);
* ``coordinator``: the coordinator alone with its subscribers (gateways and
  headsets) and ``robots`` carriers moving one hologram each, for tables of
  up to thousands of holograms (no VPT, no planning: what the coordinator
  and the fan-out cost as the table grows).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, replace
from enum import StrEnum
from typing import Any

from sarw_edge.errors import ConfigError


class Profile(StrEnum):
    FULL = "full"
    COORDINATOR = "coordinator"


#: the budgets every configuration is judged by
VPT_MIN_HZ = 10.0
#: one headset frame at 60 Hz
MOVE_P99_MAX_MS = 16.7


@dataclass(frozen=True)
class ScaleConfig:
    humans: int = 2
    robots: int = 2
    holograms: int = 6
    profile: Profile = Profile.FULL
    #: measured time (simulated under lockstep, wall-clock live), after ``warmup_s``
    seconds: float = 10.0
    warmup_s: float = 3.0
    #: VPT worker processes (0: one per core of this machine)
    workers: int = 0
    per_gateway: int = 4
    seed: int = 0
    vpt_hz: float = 10.0
    headset_hz: float = 30.0
    human_hz: float = 10.0
    #: how often a simulated human looks (its own VPT of the true scene)
    look_hz: float = 2.0
    agent_hz: float = 5.0
    move_hz: float = 10.0
    base_hz: float = 10.0
    coordinator_tick_hz: float = 50.0
    keepalive_hz: float = 1.0
    #: claim and release cycles per second of the probe's own claimant
    claim_hz: float = 2.0

    def __post_init__(self) -> None:
        limits = {"humans": (1, 64), "robots": (0, 64), "holograms": (1, 10_000), "per_gateway": (1, 64)}
        for name, (lo, hi) in limits.items():
            v = getattr(self, name)
            if not isinstance(v, int) or not lo <= v <= hi:
                raise ConfigError(f"{name}: expected an integer in [{lo}, {hi}], got {v!r}", field=name)
        if self.workers < 0:
            raise ConfigError(f"workers: expected >= 0, got {self.workers}", field="workers")
        for name in ("seconds", "vpt_hz", "headset_hz", "human_hz", "agent_hz", "move_hz", "base_hz"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name}: expected > 0, got {getattr(self, name)}", field=name)
        for name in ("warmup_s", "claim_hz"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name}: expected >= 0, got {getattr(self, name)}", field=name)
        if self.profile is Profile.COORDINATOR and self.robots > self.holograms:
            raise ConfigError(
                f"robots: the coordinator profile moves one hologram per robot, got {self.robots} robots "
                f"for {self.holograms} holograms",
                field="robots",
            )

    @property
    def vpt_workers(self) -> int:
        return self.workers or max(1, os.cpu_count() or 1)

    @property
    def gateways(self) -> int:
        return math.ceil(self.humans / self.per_gateway)

    @property
    def label(self) -> str:
        """``H4-R4-N50`` (and the profile when not ``full``)."""
        base = f"H{self.humans}-R{self.robots}-N{self.holograms}"
        return base if self.profile is Profile.FULL else f"{self.profile.value}-{base}"

    def with_(self, **changes: Any) -> ScaleConfig:
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["profile"] = self.profile.value
        return d
