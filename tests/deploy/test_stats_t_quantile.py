"""The 95 percent interval's Student-t quantile, exact for any number of seeds: the table
stopped at 30 degrees of freedom and used 1.96 beyond, so an interval over 32 seeds was
about 4 percent too narrow (1.96 against 2.040)."""

import math

import pytest

from deploy._stats import mean_ci95, student_t_two_sided, t_quantile_975

# 97.5th percentiles of Student's t, as printed in the standard tables (3 decimals)
TABLE = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 10: 2.228, 20: 2.086, 29: 2.045, 30: 2.042,
         31: 2.040, 40: 2.021, 50: 2.009, 60: 2.000, 80: 1.990, 99: 1.984, 100: 1.984, 120: 1.980, 1000: 1.962}


@pytest.mark.parametrize("df, printed", sorted(TABLE.items()))
def test_the_quantile_matches_the_printed_tables(df, printed):
    assert abs(t_quantile_975(df) - printed) <= 0.0005 + 1e-9


def test_the_series_is_the_distribution():
    assert math.isclose(student_t_two_sided(t_quantile_975(7), 7), 0.95, abs_tol=1e-11)
    assert student_t_two_sided(0.0, 4) == 0.0 and student_t_two_sided(0.0, 5) == 0.0
    assert math.isclose(student_t_two_sided(1.0, 1), 0.5)  # Cauchy: P(|T| <= 1) = 1/2
    assert t_quantile_975(10**5) == pytest.approx(1.959964, abs=1e-4)  # the normal limit
    with pytest.raises(ValueError):
        t_quantile_975(0)


def test_an_interval_over_32_seeds_uses_31_degrees_of_freedom():
    values = [float(v % 5) for v in range(32)]
    m, (lo, hi) = mean_ci95(values)
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / 31)
    assert math.isclose(hi - m, 2.0395 * sd / math.sqrt(32), rel_tol=1e-4)
