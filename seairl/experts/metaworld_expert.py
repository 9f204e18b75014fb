"""Meta-World scripted experts with a true sub-task phase per step.

The phase is read from the scripted policy's *own* branch conditions rather than
re-implemented: we parse the policy's source with :mod:`ast`, number the bodies of
the if/elif/else chain that picks the hand target (``_desired_pos``, or
``get_action`` where the policy branches there, e.g. drawer-open), and at run
time trace which body executes (``sys.settrace`` restricted to that one code
object). Phase ``k`` is the ``k``-th branch in source order; its name is the
comment written above that branch in Meta-World's source (or the condition).
A policy without branches (reach) has a single phase.
"""
from __future__ import annotations

import ast
import inspect
import sys
import textwrap
from dataclasses import dataclass

import warnings

import numpy as np

# Meta-World warns on every action that its P-gains exceed [-1, 1]; actions are clipped below.
warnings.filterwarnings("ignore", message="Constant\(s\) may be too high")


@dataclass(frozen=True)
class BranchMap:
    code: object                      # the traced function's code object
    spans: tuple[tuple[int, int], ...]  # absolute (first, last) source line of each branch body
    names: tuple[str, ...]

    def phase_of(self, lines: set[int]) -> int:
        for k, (lo, hi) in enumerate(self.spans):
            if any(lo <= ln <= hi for ln in lines):
                return k
        return 0


def _branch_map(func) -> BranchMap:
    func = inspect.unwrap(func)
    src_lines, first = inspect.getsourcelines(func)
    src = textwrap.dedent("".join(src_lines))
    fn = ast.parse(src).body[0]
    offset = first - 1
    spans, names = [], []
    raw = src.splitlines()

    def comment_above(lineno: int) -> str | None:
        i = lineno - 2
        comments = []
        while i >= 0 and raw[i].strip().startswith("#"):
            comments.insert(0, raw[i].strip().lstrip("# "))
            i -= 1
        return " ".join(comments) if comments else None

    for node in fn.body:
        if isinstance(node, ast.If):   # the first top-level if/elif/else chain
            cur = node
            while True:
                body = cur.body
                spans.append((body[0].lineno + offset, body[-1].end_lineno + offset))
                names.append(comment_above(cur.lineno) or f"if {ast.unparse(cur.test)}")
                if len(cur.orelse) == 1 and isinstance(cur.orelse[0], ast.If):
                    cur = cur.orelse[0]
                    continue
                if cur.orelse:
                    body = cur.orelse
                    spans.append((body[0].lineno + offset, body[-1].end_lineno + offset))
                    names.append(comment_above(body[0].lineno) or "otherwise")
                break
            break
    if not spans:
        names = [f"{func.__name__} (single phase)"]
        spans = [(first, first + len(src_lines))]
    return BranchMap(func.__code__, tuple(spans), tuple(names))


class MetaWorldExpert:
    """Wraps ``metaworld.policies.ENV_POLICY_MAP[task]``; ``act`` returns (action, phase)."""

    def __init__(self, task: str):
        from metaworld.policies import ENV_POLICY_MAP

        if task not in ENV_POLICY_MAP:
            raise KeyError(f"no scripted Meta-World policy for {task!r}")
        self.task = task
        self.policy = ENV_POLICY_MAP[task]()
        cls = type(self.policy)
        target = cls._desired_pos if "_desired_pos" in vars(cls) else cls.get_action
        self.branches = _branch_map(target)
        self.phase_names = self.branches.names

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray, env=None) -> tuple[np.ndarray, int]:
        lines: set[int] = set()
        code = self.branches.code

        def local(frame, event, arg):
            if event == "line":
                lines.add(frame.f_lineno)
            return local

        def global_trace(frame, event, arg):
            return local if frame.f_code is code else None

        previous = sys.gettrace()
        sys.settrace(global_trace)
        try:
            action = self.policy.get_action(np.asarray(obs, np.float64))
        finally:
            sys.settrace(previous)
        action = np.clip(np.asarray(action, np.float32), -1.0, 1.0)
        return action, self.branches.phase_of(lines)
