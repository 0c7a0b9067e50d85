"""The bench text reader, on small files written here (never the real data), and
on the real folder when it is present."""

from pathlib import Path

import numpy as np
import pytest

from hydrajax.io import DataError, parse_number, read_bench_curve

GPM = 3.785411784e-3 / 60  # m^3/s
PSI = 6894.757293168361  # Pa
HEADER = ("Current (mA) - Plot 0\tFlow (GPM) - Plot 0\tCurrent (mA) - Plot 1\t"
          "Flow (GPM) - Plot 1\tCurrent (mA) - Plot 2\tFlow (GPM) - Plot 2\t")
REAL = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "servovalve_bench"


def write(tmp_path, text, name="curve.txt"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_prefixes_cursor_columns_and_empty_cells(tmp_path):
    text = (HEADER + "\n"
            "25.1m\t-2.5\t0\t3\t-30m\t0\t\n"        # cursor columns filled: ignored
            "19m\t171.3m\t0\t-3\t30m\t0\t\n"
            "\t\t\t\t\t\t\n"                         # empty row: skipped
            "-412.3u\t1.5k\t\t\t\t\t\n"
            "-1.2e-3\t.5m\t\t\t\t\t\n")
    c = read_bench_curve(write(tmp_path, text), expect_x="current", expect_y="flow")
    np.testing.assert_allclose(c.x, [0.0251, 0.019, -412.3e-6, -1.2e-3], rtol=1e-12)
    np.testing.assert_allclose(c.y, np.array([-2.5, 0.1713, 1500.0, 0.5e-3]) * GPM, rtol=1e-12)
    assert (c.x_unit, c.y_unit) == ("A", "m^3/s")
    assert c.x_column == "Current [A]" and c.y_column == "Flow [m^3/s]"
    assert list(c.rows) == [2, 3, 5, 6] and c.skipped_rows == 1
    assert len(c.sha256) == 64


def test_pressure_column_and_unit_override(tmp_path):
    text = ("Current (mA) - Plot 0\tPressure (psi) - Plot 0\n-19m\t-3k\n1m\t480\n")
    c = read_bench_curve(write(tmp_path, text), expect_y="pressure")
    np.testing.assert_allclose(c.y, [-3000 * PSI, 480 * PSI])
    c2 = read_bench_curve(write(tmp_path, text), x_unit="mA")  # numbers taken as mA
    np.testing.assert_allclose(c2.x, [-19e-6, 1e-6])


def test_parse_number():
    assert parse_number("19.1m") == pytest.approx(0.0191)
    assert parse_number("-3k") == -3000.0
    assert parse_number("2n") == pytest.approx(2e-9)
    with pytest.raises(ValueError, match="'1.2q'"):
        parse_number("1.2q")


def test_empty_file(tmp_path):
    with pytest.raises(DataError, match=r"empty\.txt: the file is empty"):
        read_bench_curve(write(tmp_path, "", "empty.txt"))


def test_no_plot0_columns(tmp_path):
    text = "Current (mA) - Plot 1\tFlow (GPM) - Plot 1\n1m\t2\n"
    with pytest.raises(DataError, match=r"no 'Plot 0' data columns.*Plot 1"):
        read_bench_curve(write(tmp_path, text))


def test_header_only(tmp_path):
    with pytest.raises(DataError, match="hold no data rows"):
        read_bench_curve(write(tmp_path, HEADER + "\n\t\t0\t3\t\t\n"))


def test_mismatched_units(tmp_path):
    text = "Current (mA) - Plot 0\tPressure (psi) - Plot 0\n1m\t2\n"
    with pytest.raises(DataError, match=r"column 'Pressure \(psi\) - Plot 0': unit 'psi' "
                                               r"is of dimension .*expected a flow"):
        read_bench_curve(write(tmp_path, text), expect_y="flow")
    bad = "Current (wombats) - Plot 0\tFlow (GPM) - Plot 0\n1m\t2\n"
    with pytest.raises(DataError, match="unknown unit 'wombats'"):
        read_bench_curve(write(tmp_path, bad))


def test_bad_number_names_line_and_column(tmp_path):
    text = HEADER + "\n1m\t2\t\t\t\t\t\n1m\tabc\t\t\t\t\t\n"
    with pytest.raises(DataError, match=r"line 3, column 'Flow \(GPM\) - Plot 0'.*'abc'"):
        read_bench_curve(write(tmp_path, text))


@pytest.mark.skipif(not REAL.is_dir(), reason=f"real bench data folder {REAL} is absent "
                    "(it is not part of the repository)")
def test_real_bench_folder():
    """The three real files: sizes and ranges stated in their PROVENANCE.md."""
    leak = read_bench_curve(REAL / "leakage_full_range.txt", expect_x="current", expect_y="flow")
    pg = read_bench_curve(REAL / "pressure_gain.txt", expect_x="current", expect_y="pressure")
    fg = read_bench_curve(REAL / "flow_gain.txt", expect_x="current", expect_y="flow")
    assert (leak.x.size, pg.x.size, fg.x.size) == (56_800, 54_900, 52_000)
    assert leak.x.min() == pytest.approx(-24.8e-3) and leak.x.max() == pytest.approx(24.9e-3)
    assert leak.y.min() / GPM == pytest.approx(0.156, abs=1e-3)
    assert leak.y.max() / GPM == pytest.approx(0.392, abs=1e-3)
    assert np.max(np.abs(pg.y)) / PSI == pytest.approx(3000, rel=0.01)
    assert np.max(np.abs(fg.y)) / GPM == pytest.approx(2.5, rel=0.01)
