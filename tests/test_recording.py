"""The result CSV's text: a large table goes through Arrow's float formatter
(orchestrator/recording.py, ``_float_texts``), a small one through ``repr``; both
must write the same bytes, each float as Python's repr of it (the shortest text
that reads back as the same double)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator import recording


def _powers_of_ten_and_neighbours():
    """Every power of ten a double can hold, the doubles either side of it, and
    those of the bounds where Arrow's layout and repr's part (1e-9 .. 1e-4 and
    1e10 .. 1e16, with ``_float_texts``' margins)."""
    p = np.array([float(f"1e{k}") for k in range(-323, 309)])
    bounds = np.array([9e-10, 1.1e-4, 9e9, 1.1e16])
    points = np.concatenate([p, bounds])
    near = np.concatenate([points, np.nextafter(points, 0.0),
                           np.nextafter(points, np.inf)])
    with np.errstate(over="ignore"):
        return np.concatenate([near, -near, 2.5 * near, 9.999999999999999 * near])


def _every_exponent(n=200_000, seed=8):
    """Doubles from random bit patterns: every exponent, subnormals, NaNs with
    either sign and payload."""
    bits = np.random.default_rng(seed).integers(0, 2**64, n, dtype=np.uint64)
    return bits.view(np.float64)


def _whole_and_rounded(seed=9):
    """Whole numbers of every size and values with few decimals (a recorded
    integer-valued Real, a parameter such as 0.05)."""
    rng = np.random.default_rng(seed)
    size = 10.0 ** rng.integers(-12, 19, 50_000)
    return np.concatenate([np.round(rng.standard_normal(50_000) * size, d)
                           for d in range(0, 8)])


def _as_repr(values):
    return [repr(v) for v in values.tolist()]


def test_arrow_float_texts_are_repr_on_every_layout_boundary():
    for values in (_powers_of_ten_and_neighbours(), _every_exponent(),
                   _whole_and_rounded(),
                   np.array([0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 5e-324,
                             -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308])):
        texts = recording._float_texts(values).to_pylist()
        wrong = [(t, r) for t, r in zip(texts, _as_repr(values)) if t != r]
        assert not wrong, f"{len(wrong)} of {len(values)} differ from repr: {wrong[:5]}"


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1,
                max_size=50))
def test_arrow_float_texts_are_repr_on_any_doubles(values):
    values = np.array(values, dtype=np.float64)
    assert recording._float_texts(values).to_pylist() == _as_repr(values)


def test_a_large_table_is_written_as_the_small_path_writes_it(tmp_path, monkeypatch):
    """Every column type, more rows than one Arrow block, against the same table
    written value by value with repr (the small-table path)."""
    n = max(2 * recording._ARROW_ROWS + 17, recording._ARROW_FROM // 5 + 1)
    rng = np.random.default_rng(3)
    table = np.zeros(n, dtype=[("time", "f8"), ("x", "f8"), ("k", "i4"), ("on", "?"),
                               ("label", "O")])
    table["time"] = np.arange(n) * 1e-3
    table["x"] = _every_exponent(n)
    table["k"] = rng.integers(-2**31, 2**31, n)
    table["on"] = rng.integers(0, 2, n).astype(bool)
    table["label"] = [f'say "{i}", then,' for i in range(n)]
    assert n * len(table.dtype.names) >= recording._ARROW_FROM
    recording.write_csv(tmp_path / "arrow.csv", table)
    monkeypatch.setattr(recording, "_ARROW_FROM", float("inf"))
    recording.write_csv(tmp_path / "repr.csv", table)
    arrow, plain = (tmp_path / "arrow.csv").read_bytes(), (tmp_path / "repr.csv").read_bytes()
    assert arrow.count(b"\n") == n + 1
    assert arrow == plain
