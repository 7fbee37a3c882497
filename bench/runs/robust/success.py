"""What counts as a successful trial: the robot did not fall, and optionally ``--success EXPR`` holds.

``EXPR`` is a comparison of summary metrics (:data:`bench.analysis.metrics.SUMMARY_KEYS`) with numbers, combined
with ``and`` / ``or`` / ``not`` and parentheses, e.g. ``"sliding_distance_m < 0.05"`` or
``"sliding_distance_m < 0.05 and friction_limit_steps <= 100"``. It is parsed with :mod:`ast` and
evaluated by walking the tree (never ``eval``): only metric names, numeric literals, comparisons and
boolean operators are accepted; anything else is an :class:`~plant.exceptions.InputError` naming
``--success``. A trial with a missing or NaN value of any metric the expression names is not a success
(an unknown value never counts as one, whatever the expression says).

The text is bounded before it is parsed (:data:`MAX_SUCCESS_CHARS`), the tree's nesting after
(:data:`MAX_SUCCESS_DEPTH`), and the tree is evaluated with an explicit stack, never by recursion: so
no expression that passes the check at plan time can fail (``RecursionError``, ``MemoryError``) after
the trials have run.
"""

from __future__ import annotations

import ast
import functools
import math
import operator
from dataclasses import dataclass
from typing import Any, Mapping

from bench.analysis.metrics import SUMMARY_KEYS
from plant.exceptions import InputError

#: Metrics an expression may name: the numeric summary keys (``fell_reason`` is text).
NUMERIC_KEYS: tuple[str, ...] = tuple(k for k in SUMMARY_KEYS if k != "fell_reason")

_COMPARE = {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge,
            ast.Eq: operator.eq, ast.NotEq: operator.ne}
MAX_SUCCESS_CHARS = 2 * 64 * len(NUMERIC_KEYS)
"""Longest ``--success`` text [characters]: room for a two-sided comparison of every metric
(``-0.05 <= sliding_distance_m <= 0.05 and ``, under 64 characters with the longest name) twice over. The bound is
checked before :func:`ast.parse`, whose own recursion gives out at a few thousand nested operators."""

MAX_SUCCESS_DEPTH = 32
"""Deepest nesting of the expression's tree (operators, ``not``, parentheses): a condition on every metric in
sum-of-products form is 5 deep (or / and / not / comparison / signed number); 32 leaves room for any grouping a
person writes."""

_HELP = ("comparisons of summary metrics with numbers joined by and/or/not, e.g. 'sliding_distance_m < 0.05'; "
         "metrics: " + ", ".join(NUMERIC_KEYS))


@dataclass(frozen=True)
class SuccessRule:
    """``not fell`` and, when given, the expression ``extra``.

    Attributes
    ----------
    extra : str
        The ``--success`` text ('' for none).
    """

    extra: str = ""

    def __post_init__(self) -> None:
        if self.extra:
            _check(_parse(self.extra), self.extra)

    @property
    def description(self) -> str:
        """The rule in words, for reports."""
        return "did not fall" + (f" and `{self.extra}`" if self.extra else "")

    def __call__(self, summary: Mapping[str, Any]) -> bool:
        """Whether a trial with this summary succeeded."""
        fell = summary.get("fell")
        if fell is None or (isinstance(fell, float) and math.isnan(fell)) or bool(fell):
            return False
        if not self.extra:
            return True
        for name in self.names:
            try:
                if math.isnan(float(summary.get(name))):
                    return False
            except (TypeError, ValueError):
                return False
        return bool(_evaluate(_parse(self.extra).body, summary))

    @property
    def names(self) -> tuple[str, ...]:
        """The metrics the expression names."""
        if not self.extra:
            return ()
        return tuple(sorted({n.id for n in ast.walk(_parse(self.extra)) if isinstance(n, ast.Name)}))


def _parse(text: Any) -> ast.Expression:
    """The tree of ``text``, bounded in length before parsing and in depth after."""
    return _parse_text(str(text))


@functools.lru_cache(maxsize=16)
def _parse_text(text: str) -> ast.Expression:
    """:func:`_parse` of a string, once per text (a rule is applied to every trial of a map; the tree is never
    modified)."""
    if len(text) > MAX_SUCCESS_CHARS:
        raise InputError("--success", text, f"{_HELP} (at most {MAX_SUCCESS_CHARS} characters, not {len(text)})")
    try:
        tree = ast.parse(text, mode="eval")
    except (SyntaxError, RecursionError, MemoryError):  # the last two: nesting the parser cannot hold
        raise InputError("--success", text, _HELP) from None
    depth = _depth(tree.body)
    if depth > MAX_SUCCESS_DEPTH:
        raise InputError("--success", text, f"{_HELP} (nested at most {MAX_SUCCESS_DEPTH} deep, not {depth})")
    return tree


def _children(node: ast.AST) -> list[ast.AST]:
    """The operands of an accepted node, in evaluation order (none for a name or a number)."""
    if isinstance(node, ast.BoolOp):
        return list(node.values)
    if isinstance(node, ast.UnaryOp):
        return [node.operand]
    if isinstance(node, ast.Compare):
        return [node.left, *node.comparators]
    return []


def _depth(root: ast.AST) -> int:
    """The number of nodes on the longest path from ``root`` down through operands (iterative)."""
    deepest, stack = 0, [(root, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        stack.extend((child, depth + 1) for child in _children(node))
    return deepest


def _check(tree: ast.Expression, text: str) -> None:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Expression, ast.BoolOp, ast.And, ast.Or, ast.Not, ast.USub, ast.UAdd, ast.Load)):
            continue
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.Not, ast.USub, ast.UAdd)):
            continue
        if isinstance(node, ast.Compare) and all(type(op) in _COMPARE for op in node.ops):
            continue
        if type(node) in _COMPARE:
            continue
        if isinstance(node, ast.Name) and node.id in NUMERIC_KEYS:
            continue
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            continue
        what = node.id if isinstance(node, ast.Name) else type(node).__name__
        raise InputError("--success", text, f"{_HELP} (not allowed: {what})")
    if not isinstance(tree.body, (ast.Compare, ast.BoolOp)) and not (
            isinstance(tree.body, ast.UnaryOp) and isinstance(tree.body.op, ast.Not)):
        raise InputError("--success", text, f"{_HELP} (the whole expression must be a condition)")


def _evaluate(root: ast.AST, summary: Mapping[str, Any]) -> Any:
    """The value of the checked tree ``root``: a post-order walk with an explicit stack (no recursion, so the
    depth of the tree is bounded by :data:`MAX_SUCCESS_DEPTH` for readability, not for the interpreter's stack)."""
    values: dict[int, Any] = {}
    stack: list[tuple[ast.AST, bool]] = [(root, False)]
    while stack:
        node, operands_done = stack.pop()
        children = _children(node)
        if children and not operands_done:
            stack.append((node, True))
            stack.extend((child, False) for child in reversed(children))
            continue
        values[id(node)] = _apply(node, [values.pop(id(child)) for child in children], summary)
    return values[id(root)]


def _apply(node: ast.AST, operands: list[Any], summary: Mapping[str, Any]) -> Any:
    """The value of one node from the values of its operands (:func:`_children` order)."""
    if isinstance(node, ast.BoolOp):
        return all(operands) if isinstance(node.op, ast.And) else any(operands)
    if isinstance(node, ast.UnaryOp):
        value = operands[0]
        if isinstance(node.op, ast.Not):
            return not value
        return -value if isinstance(node.op, ast.USub) else +value
    if isinstance(node, ast.Compare):
        return all(_COMPARE[type(op)](left, right) for op, left, right in zip(node.ops, operands, operands[1:]))
    if isinstance(node, ast.Name):
        return float(summary[node.id])  # present and a number: checked by the caller
    if isinstance(node, ast.Constant):
        return float(node.value)
    raise InputError("--success", ast.dump(node), _HELP)  # unreachable after _check
