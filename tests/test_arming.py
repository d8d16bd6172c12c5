"""The arm request's life: pending while the tile is not ready, then armed, refused or
disarmed (``tilenode.node.arming``, pure: times are plain seconds)."""

from __future__ import annotations

import pytest

from tilenode.node.arming import ARMED, PENDING, REFUSED, ArmRequest

pytestmark = pytest.mark.timeout(10)


def test_a_request_waits_then_arms_when_the_tile_is_ready() -> None:
    arm = ArmRequest(wait=5.0)
    assert not arm.pending and arm.answer is None
    arm.request("r1", now=100.0)
    assert arm.update(100.0, False, "no pattern yet") == PENDING
    assert arm.pending
    assert (arm.answer.id, arm.answer.result, arm.answer.reason) == \
        ("r1", "pending", "no pattern yet")
    assert arm.update(104.9, True, "") == ARMED
    assert not arm.pending
    assert (arm.answer.id, arm.answer.result) == ("r1", "armed")


def test_a_request_is_refused_once_its_wait_is_over() -> None:
    arm = ArmRequest(wait=5.0)
    arm.request(7, now=10.0)
    assert arm.update(14.99, False, "waiting for neighbour N") == PENDING
    assert arm.update(15.0, False, "waiting for neighbour N") == REFUSED
    assert not arm.pending
    assert (arm.answer.id, arm.answer.result, arm.answer.reason) == \
        (7, "refused", "waiting for neighbour N")


def test_the_pending_answer_changes_only_with_its_reason() -> None:
    # a state goes out at once when the answer changes: it must not change every tick
    arm = ArmRequest(wait=5.0)
    arm.request("r", now=0.0)
    arm.update(0.0, False, "no pattern yet")
    first = arm.answer
    arm.update(0.01, False, "no pattern yet")
    assert arm.answer is first
    arm.update(0.02, False, "clock estimate still settling")
    assert arm.answer is not first and arm.answer.reason == "clock estimate still settling"


def test_a_hold_refuses_a_pending_request_and_nothing_else() -> None:
    arm = ArmRequest(wait=5.0)
    assert arm.cancel("a hold came first") is False
    assert arm.answer is None
    arm.request("r", now=0.0)
    assert arm.cancel("a hold came first") is True
    assert not arm.pending
    assert (arm.answer.result, arm.answer.reason) == ("refused", "a hold came first")


def test_a_disarm_drops_the_pending_request() -> None:
    arm = ArmRequest(wait=5.0)
    arm.request("r", now=0.0)
    arm.disarmed("d")
    assert not arm.pending
    assert (arm.answer.id, arm.answer.result) == ("d", "disarmed")


def test_a_new_request_replaces_the_pending_one_and_its_wait() -> None:
    arm = ArmRequest(wait=5.0)
    arm.request("old", now=0.0)
    arm.request("new", now=4.0)
    assert arm.update(6.0, False, "no pattern yet") == PENDING  # the old wait ended at 5
    assert arm.answer.id == "new"
    assert arm.update(9.0, False, "no pattern yet") == REFUSED
