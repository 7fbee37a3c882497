"""What counts as a successful trial: the robot did not fall, and optionally ``--success EXPR`` holds.

``EXPR`` is a comparison of summary metrics (:data:`bench.analysis.metrics.SUMMARY_KEYS`) with numbers, combined
with ``and`` / ``or`` / ``not`` and parentheses, e.g. ``"sliding_distance_m < 0.05"`` or
``"sliding_distance_m < 0.05 and friction_limit_steps <= 100"``. It is parsed with :mod:`ast` and
evaluated by walking the tree (never ``eval``): only metric names, numeric literals, comparisons and
boolean operators are accepted; anything else is an :class:`~plant.exceptions.InputError` naming
``--success``. A trial with a missing or NaN value of any metric the expression names is not a success
(an unknown value never counts as one, whatever the expression says).
"""

from __future__ import annotations

import ast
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


def _parse(text: str) -> ast.Expression:
    try:
        return ast.parse(str(text), mode="eval")
    except SyntaxError:
        raise InputError("--success", text, _HELP) from None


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


def _evaluate(node: ast.AST, summary: Mapping[str, Any]) -> Any:
    if isinstance(node, ast.BoolOp):
        values = (_evaluate(v, summary) for v in node.values)
        return all(values) if isinstance(node.op, ast.And) else any(values)
    if isinstance(node, ast.UnaryOp):
        value = _evaluate(node.operand, summary)
        if isinstance(node.op, ast.Not):
            return not value
        return -value if isinstance(node.op, ast.USub) else +value
    if isinstance(node, ast.Compare):
        left = _evaluate(node.left, summary)
        for op, right_node in zip(node.ops, node.comparators):
            right = _evaluate(right_node, summary)
            if not _COMPARE[type(op)](left, right):
                return False
            left = right
        return True
    if isinstance(node, ast.Name):
        return float(summary[node.id])  # present and a number: checked by the caller
    if isinstance(node, ast.Constant):
        return float(node.value)
    raise InputError("--success", ast.dump(node), _HELP)  # unreachable after _check
