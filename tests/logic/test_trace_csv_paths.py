"""The plain-CSV fast path of ``Trace.from_csv_text`` reads what the general reader reads."""

import numpy as np
import pytest

from stlplan.errors import TraceError
from stlplan.logic.trace import Trace, _plain_table, _table


def test_plain_and_general_readers_agree_bit_for_bit():
    rng = np.random.default_rng(0)
    v = np.concatenate([rng.normal(size=5000) * 10.0 ** rng.integers(-300, 300, 5000),
                        rng.uniform(-1, 1, 5000)])
    text = "time, x ,y\n" + "".join(f"{i},{float(x)!r},{x:.17g}\n" for i, x in enumerate(v))
    header, plain = _plain_table(text)
    gheader, general, lines = _table(text, "t.csv")
    assert header == gheader == ["time", "x", "y"] and lines[-1] == len(v) + 1
    assert np.array_equal(plain, general)


@pytest.mark.parametrize("cell", ["1d5", "0x10", "1_000", "inf", "nan", "1e400", "", "1 2",
                                  '"1"', "True"])
def test_a_cell_the_c_reader_would_not_read_as_float_does_goes_the_general_way(cell):
    text = f"time,x\n0,1\n1,{cell}\n"
    assert _plain_table(text) is None
    try:
        ref = Trace.from_csv_text(text, "t.csv").signals["x"][1]
    except TraceError as e:
        assert "t.csv:3" in str(e)                 # named by its line, as always
    else:
        assert ref == float(cell.strip('"'))


def test_an_irregular_stamp_is_named_by_its_line_on_the_fast_path():
    text = "time,x\n" + "".join(f"{k},{k}\n" for k in range(10)) + "10.5,1\n"
    assert _plain_table(text) is not None
    with pytest.raises(TraceError, match="t.csv:12"):
        Trace.from_csv_text(text, "t.csv")
