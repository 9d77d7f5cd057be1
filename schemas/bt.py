"""Behaviour-tree executor status."""
from __future__ import annotations

from typing import Literal, Optional

from .base import Message, Record
from .domain import IntentState


class BtNode(Record):
    """One node of the tree as last ticked (depth-first order)."""

    name: str
    kind: str
    status: Literal["RUNNING", "SUCCESS", "FAILURE", "INVALID"]
    depth: int


class BtStatus(Message, kw_only=True):
    """Progress of the intent being executed: its plan (steps, current index), the active leaf,
    the tree snapshot, and the result with a reason when it did not succeed."""

    intent_id: Optional[str] = None
    state: IntentState = "idle"
    active_node: str = ""
    plan: list[str] = []
    plan_index: int = 0
    tree: list[BtNode] = []
    reason: str = ""
