"""The sensors' white noise, drawn in blocks (sim2d._noise): the same draws as the seeded
generator's gauss(), so that a seed keeps giving the trajectory it gave before."""

from __future__ import annotations

import math
import random
import statistics

import pytest

from sim2d import SensorParams, Sensors
from sim2d._noise import normal_draws


def test_block_draws_are_the_generators_gauss_draws_in_order():
    for seed in range(5):
        expected = random.Random(seed)
        got = random.Random(seed)
        # a direct gauss() call first leaves half a pair pending, as the gyro bias draw does
        assert got.gauss() == expected.gauss()
        stream = normal_draws(got, block=3)  # small blocks: several refills below
        assert [next(stream) for _ in range(1001)] == [expected.gauss() for _ in range(1001)]


def test_a_bad_block_size_is_refused():
    with pytest.raises(ValueError, match="block"):
        normal_draws(random.Random(0), block=0)


def test_gyro_noise_at_rest_has_the_datasheet_std_and_follows_the_seed():
    p = SensorParams(gyro_bias_std=0.0)

    def gyro(seed: int) -> list[float]:
        s = Sensors(p, random.Random(seed), 25.0)
        return [s.read(i * 1e-3, 0.0, 0.0, 9.81, 0.0, 0.0, 0.0).gyro_y for i in range(4000)]

    a = gyro(1)
    # 0.1 deg/s per sample against a 0.061 deg/s LSB: within 5 % over 4000 samples
    assert statistics.pstdev(a) == pytest.approx(p.gyro_noise, rel=0.05)
    assert abs(statistics.fmean(a)) < 4 * p.gyro_noise / math.sqrt(len(a))
    assert gyro(1) == a and gyro(2) != a
