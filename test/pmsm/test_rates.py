"""What a 1 kHz loop (the rate a ROS 2 topic loop sustains) does to scheme A, and the time-scaled re-tune.

The chapter samples at 8 kHz. At τ = 1 ms its gains lose S1's accuracy (the discretisation residual of
the 3-sliding law grows with τ³); the time-scaled preset `scheme_a_1khz` (α_base = 3300, λc = 1.5)
restores S1 and S3-a at 1 kHz. Figures for docs/performance.md.
"""
import pytest

from robust_control_ros.pmsm.metrics import metric_value
from robust_control_ros.pmsm.simulate import check

TAU_1KHZ = 1e-3


@pytest.mark.slow
def test_chapter_gains_miss_s1_at_1_khz():
    log, results = check('pmsm_s1', tau=TAU_1KHZ)
    assert not all(r.passed for r in results)
    assert metric_value(log, 'emax') > 1e-2


@pytest.mark.slow
@pytest.mark.parametrize('scenario', ['pmsm_s1', 'pmsm_s3a'])
def test_time_scaled_preset_passes_at_1_khz(scenario):
    log, results = check(scenario, tau=TAU_1KHZ, gains='scheme_a_1khz')
    failed = [(r.criterion.metric, r.value) for r in results if not r.passed]
    assert not failed, failed
    assert len(log.t) == pytest.approx(4.0 / TAU_1KHZ, abs=2)
