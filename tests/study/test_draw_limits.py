"""Monte Carlo draws at the limits of floating point: every draw is finite and within its
bounds, or the study is refused before anything flies.

A uniform draw whose span overflows (``high - low`` beyond the largest float) is drawn as
``low * (1 - u) + high * u``; a normal draw is refused unless ``mean ± 20 std`` is finite; a
truncated normal is drawn within its bounds even where its band's probability underflows.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir
from scipy.special import ndtr, ndtri
from study_helpers import write_study

from slenderflight.cli import main
from slenderflight.study import Plan, draw_values, study_from_dict
from slenderflight.study.plan import NORMAL_REACH, check_draws
from slenderflight.study.spec import Draw

# as tests/property/conftest.py: Hypothesis's caches go outside the checkout
set_hypothesis_home_dir(
    os.path.join(
        tempfile.gettempdir(), f"slenderflight-hypothesis-{getattr(os, 'getuid', lambda: 0)()}"
    )
)
PROPERTY = settings(max_examples=300, deadline=None, derandomize=True, database=None)
BIG = sys.float_info.max
FIELD = "initial.joint_angle_deg"  # a field that takes 0 (load_study tries the draw there)
FINITE = st.floats(allow_nan=False, allow_infinity=False)
POSITIVE = st.floats(min_value=0.0, exclude_min=True, allow_nan=False, allow_infinity=False)
SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


def _value(draw: Draw, seed: int, index: int = 0) -> float:
    """Flight ``index``'s value of ``draw`` in a study of master seed ``seed``."""
    return draw_values(SimpleNamespace(seed=seed, draws=[draw]), index)[draw.field]


def _rng(seed: int, index: int = 0) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def _draw(**params) -> Draw:
    return Draw(field=FIELD, **params)


def test_a_uniform_span_beyond_the_largest_float_is_drawn_within_its_bounds():
    """Before: an OverflowError traceback from numpy's uniform. Reference: a uniform on
    [-1, 1] scaled by 1e308 (mean 0, standard deviation 1 / sqrt(3))."""
    spec = study_from_dict(
        {
            "base": "paper",
            "base_modes": 0,
            "samples": 400,
            "draws": [{"field": FIELD, "distribution": "uniform", "low": -1e308, "high": 1e308}],
        }
    ).spec
    scaled = np.array([f.values[FIELD] / 1e308 for f in Plan.of(spec).flights()])
    assert np.isfinite(scaled).all() and scaled.min() >= -1.0 and scaled.max() <= 1.0
    assert abs(scaled.mean()) < 4 / math.sqrt(3) / math.sqrt(400)
    assert abs(scaled.std() * math.sqrt(3) - 1.0) < 0.1


UNIFORM_STUDY = """\
study_version = 1
name = "wide"
base = "paper"
base_modes = 0
samples = 3

[[draws]]
field = "initial.joint_angle_deg"
distribution = "uniform"
low = -1e308
high = 1e308
"""


def test_a_study_of_such_a_draw_flies_to_its_end(tmp_path, capsys):
    """Before: the whole study aborted with an OverflowError traceback. Reference: the
    rule of docs/studies.md, a drawn value outside the case's bounds is a row with status
    error (exit 3: flights failed)."""
    path = write_study(tmp_path, UNIFORM_STUDY)
    assert main(["study", str(path), "-o", str(tmp_path / "o"), "--executor", "serial"]) == 3
    assert "wide: 3 of 3 flights (3 error)" in capsys.readouterr().out


NORMAL_STUDY = UNIFORM_STUDY.replace('"uniform"', '"normal"').replace(
    "low = -1e308\nhigh = 1e308", "mean = 0.0\nstd = 1e307"
)


def test_a_normal_draw_that_could_overflow_is_refused_before_anything_flies(tmp_path, capsys):
    """Before: draws of +-inf flown as error rows. Now one error line naming the draw's
    field and what is allowed, and no store written."""
    path = write_study(tmp_path, NORMAL_STUDY)
    out = tmp_path / "o"
    assert main(["study", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"error: draws.0.std ({FIELD}): a normal draw reaches mean ± 20 std")
    assert "must be finite" in err and "got mean=0.0, std=1e+307" in err
    assert not (out / "study.json").exists()


def test_the_widest_normal_allowed_draws_finite_values():
    """Reference: numpy's normal factor stays within 13.7 in magnitude, so mean ± 20 std
    finite bounds every draw."""
    draw = _draw(distribution="normal", mean=0.0, std=BIG / NORMAL_REACH)
    check_draws(SimpleNamespace(draws=[draw]))
    values = np.array([_value(draw, 5, i) for i in range(2000)])
    assert np.isfinite(values).all() and (np.abs(values) > BIG / NORMAL_REACH).any()
    with pytest.raises(ValueError, match=r"draws\.0\.std"):
        check_draws(SimpleNamespace(draws=[_draw(distribution="normal", mean=BIG, std=1e292)]))


@PROPERTY
@given(low=FINITE, high=FINITE, seed=SEEDS)
@example(low=-1e308, high=1e308, seed=0)
@example(low=-BIG, high=BIG, seed=1)
def test_a_uniform_draw_is_finite_within_its_bounds_and_numpys_where_numpy_can(low, high, seed):
    """Reference: ``Generator.uniform(low, high)`` of the same generator, bit for bit,
    wherever ``high - low`` is finite (a study's draws are those of before)."""
    assume(high > low)
    value = _value(_draw(distribution="uniform", low=low, high=high), seed)
    assert math.isfinite(value) and low <= value <= high
    if math.isfinite(high - low):
        assert value == _rng(seed).uniform(low, high)


@PROPERTY
@given(mean=FINITE, std=POSITIVE, seed=SEEDS)
def test_a_normal_draw_is_refused_or_finite(mean, std, seed):
    draw = _draw(distribution="normal", mean=mean, std=std)
    if not math.isfinite(abs(mean) + NORMAL_REACH * std):
        with pytest.raises(ValueError, match=r"draws\.0\.std"):
            check_draws(SimpleNamespace(draws=[draw]))
        return
    check_draws(SimpleNamespace(draws=[draw]))
    for index in range(5):
        assert math.isfinite(_value(draw, seed, index))


@PROPERTY
@given(mean=FINITE, std=POSITIVE, low=FINITE, high=FINITE, seed=SEEDS)
def test_a_truncated_normal_draw_is_finite_within_its_bounds(mean, std, low, high, seed):
    assume(high > low)
    draw = _draw(distribution="truncnormal", mean=mean, std=std, low=low, high=high)
    check_draws(SimpleNamespace(draws=[draw]))
    for index in range(3):
        value = _value(draw, seed, index)
        assert math.isfinite(value) and low <= value <= high


def _before(rng: np.random.Generator, mean, std, low, high) -> float:
    """The truncated normal as drawn before these limits (the inverse CDF throughout)."""
    a, b = (low - mean) / std, (high - mean) / std
    sign = 1.0
    if a > 0.0:
        a, b, sign = -b, -a, -1.0
    u = rng.uniform(ndtr(a), ndtr(b))
    z = sign * float(ndtri(u))
    return min(max(mean + std * z, low), high)


@pytest.mark.parametrize(
    "params", [(0.0, 1.0, -0.5, 2.0), (1.0, 0.3, 1.2, 9.0), (5.0, 2.0, -30.0, 4.0)]
)
def test_an_ordinary_truncated_normal_draws_what_it_drew_before(params):
    """Reference: the inverse-CDF draw of before, bit for bit (a resumed study's draws)."""
    mean, std, low, high = params
    draw = _draw(distribution="truncnormal", mean=mean, std=std, low=low, high=high)
    for index in range(300):
        assert _value(draw, 9, index) == _before(_rng(9, index), *params)


def _moments(a: float, b: float) -> tuple[float, float]:
    """Mean and standard deviation of a standard normal truncated to [a, b] (a band in a
    tail clipped 50 from its inner end: what lies beyond weighs less than exp(-50 * 38))."""
    mpmath = pytest.importorskip("mpmath")
    if a > 0.0:
        b = min(b, a + 50.0)
    elif b < 0.0:
        a = max(a, b - 50.0)
    with mpmath.workdps(50):
        a, b = mpmath.mpf(a), mpmath.mpf(b)
        # the band's probability, as a difference of upper tails (no cancellation above 0)
        mass = mpmath.ncdf(-a) - mpmath.ncdf(-b) if a > 0 else mpmath.ncdf(b) - mpmath.ncdf(a)
        pa, pb = mpmath.npdf(a), mpmath.npdf(b)
        mean = (pa - pb) / mass
        var = 1 + (a * pa - b * pb) / mass - mean**2
        return float(mean), float(mpmath.sqrt(var))


@pytest.mark.parametrize(
    ("low", "high"), [(40.0, 50.0), (-50.0, -40.0), (38.0, 1e300), (-1e3, -999.9)]
)
def test_a_truncated_normal_far_in_a_tail_follows_its_distribution(low, high):
    """Before: every draw at one bound (the band's probability underflows to 0). Reference:
    the truncated normal's mean and standard deviation at 50 digits (mpmath), 4000 draws."""
    draw = _draw(distribution="truncnormal", mean=0.0, std=1.0, low=low, high=high)
    values = np.array([_value(draw, 3, i) for i in range(4000)])
    want_mean, want_std = _moments(low, high)
    assert abs(values.mean() - want_mean) < 4 * want_std / math.sqrt(4000)
    assert abs(values.std() / want_std - 1.0) < 0.1


def test_a_truncated_normal_narrow_against_its_std_is_flat_across_its_band():
    """Before: every draw at the mean (the band's probability rounds to 0). Reference: a
    uniform on the band (the density is flat across it to 1e-300)."""
    draw = _draw(distribution="truncnormal", mean=0.0, std=1e300, low=0.0, high=1.0)
    values = np.array([_value(draw, 3, i) for i in range(4000)])
    assert values.min() >= 0.0 and values.max() <= 1.0
    assert abs(values.mean() - 0.5) < 4 / math.sqrt(12) / math.sqrt(4000)
    assert abs(values.std() * math.sqrt(12) - 1.0) < 0.1


def test_a_band_beyond_1e154_std_draws_its_end_nearest_the_mean():
    """Reference: the band's spread, 1 / |b| std, is below a double's resolution of b."""
    upper = _draw(distribution="truncnormal", mean=1e308, std=1.0, low=-BIG, high=-1e308)
    lower = _draw(distribution="truncnormal", mean=0.0, std=1.0, low=1e200, high=1e201)
    assert {_value(upper, 1, i) for i in range(20)} == {-1e308}
    assert {_value(lower, 1, i) for i in range(20)} == {1e200}
