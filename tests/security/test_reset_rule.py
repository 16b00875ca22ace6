"""Who may reset the table: only the coordinator's role asks ``coord/reset``
(its referee, on the coordinator's device); a robot or a gateway cannot
declare it, and the relay's access rules let no other device's query in."""

from __future__ import annotations

import pytest
import zenoh

from sarw_edge.errors import ConfigError
from sarw_edge.node.uses import Action, Uses
from sarw_edge.runtime.device import load_device
from sarw_edge.security.policy import Policy, access_control, device_rules, node_rules
from sarw_testkit.procs import REPO

LAB = REPO / "deploy" / "lab"
RESET = "sarw/lab/coord/reset"
ASK = Uses(queries=("coord.reset",))


def covers(exprs: list[str] | set[str], key: str) -> bool:
    return any(zenoh.KeyExpr(e).includes(zenoh.KeyExpr(key)) for e in exprs)


@pytest.mark.parametrize("role", ["robot", "gateway", "inspect"])
def test_a_robot_or_a_gateway_may_not_ask_for_a_reset(role: str) -> None:
    with pytest.raises(ConfigError, match=f"role '{role}' does not allow"):
        node_rules(ASK, "lab", None, "dev", "n", role)


def test_the_coordinators_role_asks_and_answers_it() -> None:
    assert node_rules(ASK, "lab", None, "coordinator", "referee", "coordinator")[Action.QUERY] == [RESET]
    answers = node_rules(Uses(answers=("coord.reset",)), "lab", None, "coordinator", "c", "coordinator")
    assert answers[Action.ANSWER] == [RESET]


def test_in_the_lab_only_the_coordinators_device_gets_a_reset_in() -> None:
    p = Policy("lab")
    for f in ("coordinator", "robot", "gateway"):
        dr = device_rules(load_device(LAB / f"{f}.yaml", check_files=False))
        p.devices[dr.device] = dr
    assert covers(p.devices["coordinator"].rules[Action.QUERY], RESET)
    assert covers(p.devices["coordinator"].rules[Action.ANSWER], RESET)
    for dev in ("robot1", "hololens-gw"):
        assert not covers(p.devices[dev].rules[Action.QUERY], RESET), dev
    acl = access_control(p, "coordinator")
    rules = {r["id"]: r for r in acl["rules"]}

    def queries_in(policy_id: str) -> set[str]:
        (pol,) = [x for x in acl["policies"] if x["id"] == policy_id]
        out: set[str] = set()
        for rid in pol["rules"]:
            r = rules[rid]
            if "ingress" in r["flows"] and "query" in r["messages"] and rid != "declarations":
                out |= set(r["key_exprs"])
        return out

    # the coordinator's router: its own nodes (loopback) may ask, no other device's link may
    assert covers(queries_in("local"), RESET)
    for dev in ("robot1", "hololens-gw"):
        got = queries_in(f"device:{dev}")
        assert got and not covers(got, RESET), dev
