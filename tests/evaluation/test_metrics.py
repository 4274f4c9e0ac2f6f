import pytest

from gripsight.evaluation.metrics import Confusion, objective_value


def test_hand_computed_confusion() -> None:
    # labels:    S S S S N N N N N N
    # predicted: S S S N S N N N N N
    labels = [True] * 4 + [False] * 6
    predicted = [True, True, True, False, True] + [False] * 5
    c = Confusion.from_pairs(zip(labels, predicted, strict=True))
    assert (c.tp, c.fn, c.fp, c.tn) == (3, 1, 1, 5)
    assert c.accuracy == pytest.approx(0.8)
    assert c.precision == pytest.approx(0.75)
    assert c.recall == pytest.approx(0.75)
    assert c.f1 == pytest.approx(0.75)
    assert objective_value(c, "accuracy") == pytest.approx(0.8)
    assert objective_value(c, "recall2") == pytest.approx((2 * 0.75 + 0.8) / 3)


def test_s0_table_1_numbers_are_consistent() -> None:
    # S0 Table 1 (all objects) reports precision 87.99 % and recall 75.00 % on 840
    # sequences; F1 follows from them.
    c = Confusion(tp=315, fp=43, tn=377, fn=105)
    assert c.recall == pytest.approx(0.75)
    assert c.precision == pytest.approx(0.8799, abs=1e-3)
    assert c.f1 == pytest.approx(0.8098, abs=1e-3)


def test_empty_and_degenerate() -> None:
    assert Confusion().accuracy == 0.0
    only_negatives = Confusion(tn=5)
    assert only_negatives.accuracy == 1.0
    assert only_negatives.precision == 0.0 and only_negatives.recall == 0.0
    assert only_negatives.f1 == 0.0
    assert set(Confusion(1, 2, 3, 4).to_dict()) == {
        "accuracy", "precision", "recall", "f1", "tp", "fp", "tn", "fn"}
