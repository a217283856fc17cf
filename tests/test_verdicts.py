"""The verdict rule of the result tables: the paired t-interval over seeds against the machine floor."""

import pytest

from bimapper.experiments.stats import MACHINE_FLOOR, paired_verdict


def test_interval_by_hand_and_each_verdict():
    # +5, +6, +5.5 points: mean 5.5, s 0.5, t(0.975, 2) = 4.3027 -> half 4.3027 * 0.5 / sqrt(3) = 1.242
    v = paired_verdict([0.05, 0.06, 0.055])
    assert v.n == 3 and v.mean == pytest.approx(0.055)
    assert v.low == pytest.approx(0.055 - 0.012421, abs=1e-5) and v.high == pytest.approx(0.055 + 0.012421, abs=1e-5)
    assert v.verdict == "ahead" and v.cell() == "+5.5 [+4.3, +6.7] ahead"
    assert paired_verdict([-0.05, -0.06, -0.055]).verdict == "behind"
    assert paired_verdict([0.003, 0.004, 0.0035]).verdict == "same"  # [+0.2, +0.5] inside +-2.2
    # the interval touches the floor: three seeds ask for five; with five it stays open
    assert paired_verdict([0.01, 0.03, 0.02]).verdict == "open: 5 seeds"  # [-0.5, +4.5]
    assert paired_verdict([0.01, 0.03, 0.02, 0.01, 0.03]).verdict == "open"
    one = paired_verdict([-0.01])
    assert one.low is None and one.cell() == "-1.0 one seed"


def test_a_mean_beyond_the_floor_with_a_wide_interval_is_not_a_verdict():
    # 3.5 points ahead on two seeds, 1 on the third: the mean (+2.7) is beyond the floor, the interval is not
    v = paired_verdict([0.035, 0.035, 0.01])
    assert v.mean > MACHINE_FLOOR and v.low < MACHINE_FLOOR and v.verdict == "open: 5 seeds"
    with pytest.raises(ValueError, match="no paired differences"):
        paired_verdict([])
