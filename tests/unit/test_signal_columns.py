"""Table columns of the recorded signals: per joint ``_1, _2, ...``, per task axis the wall's frame."""

import numpy as np
import pytest

from anic.engine import TASK_SIGNALS, task_axis_names
from anic.results.rundir import columns


@pytest.mark.parametrize(
    ("d", "names"),
    [(1, ["n"]), (2, ["n", "t1"]), (3, ["n", "t1", "t2"]), (6, ["n", "t1", "t2", "rn", "rt1", "rt2"])],
)
def test_task_axis_names(d, names):
    assert task_axis_names(d) == names


def test_task_axis_names_refuses_other_sizes():
    with pytest.raises(ValueError, match="4 coordinates"):
        task_axis_names(4)


def test_columns_name_task_signals_by_axis_and_joint_signals_by_number():
    """A 7-joint arm on a 3-D position task: q has 7 numbered columns, X and F_e three axis columns
    each, and a block's own task signal is named by axis too."""
    T = 5
    sig = {
        "t": np.arange(T) * 1e-3,
        "q": np.ones((T, 7)),
        "X": np.arange(3 * T).reshape(T, 3),
        "F_e": np.zeros((T, 3)),
        "z1": np.ones((T, 3)),
    }
    table = {k: ("-", k) for k in sig}
    names, data, meta = columns(sig, table, TASK_SIGNALS | {"z1"})
    assert names == ["t", *(f"q_{j}" for j in range(1, 8)), "X_n", "X_t1", "X_t2", "F_e_n", "F_e_t1", "F_e_t2", "z1_n", "z1_t1", "z1_t2"]
    np.testing.assert_array_equal(data[:, names.index("X_t2")], sig["X"][:, 2])
    assert meta["X_t1"]["description"].endswith("axis t1") and meta["q_7"]["description"].endswith("joint 7")
