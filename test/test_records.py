"""The CSV record helpers (dobc_ros.core.records): in-process, exact."""

import numpy as np

from dobc_ros.core.records import columns_of


def test_columns_of_gives_a_vector_in_index_order_whatever_the_file_order():
    # dhat_2 before dhat_1 and e_10 after e_9 in the file: the vector must come out dhat_1, dhat_2 and
    # e_1 .. e_10 (by the number, not by the text: "e_10" < "e_9" as strings); an exact name is one column;
    # prefixes that only start the same ("e" against "extra_1") are not taken
    columns = ["t", "dhat_2", "extra_1", "dhat_1", *[f"e_{j}" for j in (3, 1, 2, 4, 5, 6, 7, 8, 9, 10)], "v"]
    data = np.arange(len(columns), dtype=float)[None, :] * np.ones((2, 1))
    col = {c: float(i) for i, c in enumerate(columns)}
    assert columns_of(columns, data, "dhat")[0].tolist() == [col["dhat_1"], col["dhat_2"]]
    assert columns_of(columns, data, "e")[0].tolist() == [col[f"e_{j}"] for j in range(1, 11)]
    assert columns_of(columns, data, "v").shape == (2, 1) and columns_of(columns, data, "v")[0, 0] == col["v"]
