"""Binary classification metrics and the objectives S0 optimises (S0 §3)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Literal

__all__ = ["Confusion", "Objective", "objective_value", "OBJECTIVES"]

#: ``accuracy``: S0 Table 1. ``recall2``: S0 Table 2, recall weighted 2:1 over accuracy,
#: ``(2 * recall + accuracy) / 3``.
Objective = Literal["accuracy", "recall2"]
OBJECTIVES: tuple[Objective, ...] = ("accuracy", "recall2")


@dataclass(frozen=True)
class Confusion:
    """A confusion matrix of a binary classifier (positive = slip).

    Ratios with a zero denominator are 0.0 (no positives predicted: precision 0).

    Examples
    --------
    >>> c = Confusion.from_pairs([(True, True), (True, False), (False, False), (False, True)])
    >>> c.tp, c.fn, c.tn, c.fp, c.accuracy
    (1, 1, 1, 1, 0.5)
    """

    tp: int = 0
    fp: int = 0
    tn: int = 0
    fn: int = 0

    @classmethod
    def from_pairs(cls, pairs: Iterable[tuple[bool, bool]]) -> Confusion:
        """Count ``(label, predicted)`` pairs."""
        tp = fp = tn = fn = 0
        for label, predicted in pairs:
            if label and predicted:
                tp += 1
            elif label:
                fn += 1
            elif predicted:
                fp += 1
            else:
                tn += 1
        return cls(tp, fp, tn, fn)

    @property
    def total(self) -> int:
        """Number of cases."""
        return self.tp + self.fp + self.tn + self.fn

    @property
    def accuracy(self) -> float:
        """(tp + tn) / total."""
        return (self.tp + self.tn) / self.total if self.total else 0.0

    @property
    def precision(self) -> float:
        """tp / (tp + fp)."""
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else 0.0

    @property
    def recall(self) -> float:
        """tp / (tp + fn)."""
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else 0.0

    @property
    def f1(self) -> float:
        """Harmonic mean of precision and recall."""
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r else 0.0

    def to_dict(self) -> dict[str, Any]:
        """``{"accuracy", "precision", "recall", "f1", "tp", "fp", "tn", "fn"}``."""
        return {
            "accuracy": self.accuracy,
            "precision": self.precision,
            "recall": self.recall,
            "f1": self.f1,
            "tp": self.tp,
            "fp": self.fp,
            "tn": self.tn,
            "fn": self.fn,
        }


def objective_value(confusion: Confusion, objective: Objective) -> float:
    """The value S0's threshold optimisation maximises.

    ``accuracy`` (S0 Table 1) or ``recall2``, recall weighted twice as much as accuracy
    (S0 Table 2): ``(2 * recall + accuracy) / 3``.
    """
    if objective == "accuracy":
        return confusion.accuracy
    return (2.0 * confusion.recall + confusion.accuracy) / 3.0
