"""Fixed-point arithmetic of the firmware core, through the native library, against exact
rational arithmetic: saturating add/sub/neg, the state x coefficient product (every shift),
rounding shifts. Rounding: to nearest, ties towards +infinity; saturation to int32."""
from fractions import Fraction
import math

from hypothesis import given, settings, strategies as st

from wristctl import sil

I32 = st.integers(-(2**31), 2**31 - 1)
I16 = st.integers(-(2**15), 2**15 - 1)
LO, HI = -(2**31), 2**31 - 1
L = sil.lib()


def sat(v: int) -> int:
    return max(LO, min(HI, v))


def round_half_up(q: Fraction) -> int:
    return math.floor(q + Fraction(1, 2))


@given(I32, I32)
def test_add_sub_neg_saturate(a, b):
    assert L.wr_fx_add(a, b) == sat(a + b)
    assert L.wr_fx_sub(a, b) == sat(a - b)
    assert L.wr_fx_neg(a) == sat(-a)


@settings(max_examples=3000)
@given(I32, I16, st.integers(0, 31))
def test_mulk_exact_rounding_and_saturation(x, k, s):
    exact = Fraction(x * k, 2**s)
    assert L.wr_fx_mulk(x, k, s) == sat(round_half_up(exact))


@settings(max_examples=3000)
@given(I32, I16, st.integers(8, 31))
def test_mulf_per_tick_product(x, k, s):
    """The per-tick product: floor(x k / 2^16) first (exact), then rounded to nearest when S > 16,
    or scaled up with saturation when S <= 16 (floor at the 2^(16-S) granularity)."""
    h = math.floor(Fraction(x * k, 2**16))
    want = math.floor(Fraction(h, 2 ** (s - 16)) + Fraction(1, 2)) if s > 16 else sat(h * 2 ** (16 - s))
    assert L.wr_fx_mulf(x, k, s) == want
    if s > 16:  # within one LSB of the exactly rounded product
        assert abs(want - round_half_up(Fraction(x * k, 2**s))) <= 1


@given(st.integers(-(2**20), 2**20), I16, st.integers(0, 31))
def test_mulk_small_values_exact(x, k, s):
    assert L.wr_fx_mulk(x, k, s) == sat(round_half_up(Fraction(x * k, 2**s)))


@given(I32, st.integers(0, 31))
def test_rounding_shift_ties_up(x, s):
    assert L.wr_fx_rshr(x, s) == round_half_up(Fraction(x, 2**s))


def test_ties_go_up_both_signs():
    assert L.wr_fx_rshr(3, 1) == 2  # 1.5 -> 2
    assert L.wr_fx_rshr(-3, 1) == -1  # -1.5 -> -1
    assert L.wr_fx_mulk(1, 1, 1) == 1  # 0.5 -> 1
    assert L.wr_fx_mulk(-1, 1, 1) == 0  # -0.5 -> 0


@given(I32, st.integers(0, 31))
def test_left_shift_saturates(x, s):
    assert L.wr_fx_shl(x, s) == sat(x * 2**s)


@given(I32, I32)
def test_wide_product(a, b):
    # Q3_28 x Q7_24 -> Q7_24 (set-up path, 64-bit)
    assert L.wr_fx_mul_wide_28_24_24(a, b) == sat(round_half_up(Fraction(a * b, 2**28)))


def test_extremes():
    assert L.wr_fx_mulk(LO, -(2**15), 0) == HI
    assert L.wr_fx_mulk(LO, -(2**15), 31) == 2**15
    assert L.wr_fx_mulk(HI, 2**15 - 1, 0) == HI
    assert L.wr_fx_mulk(LO, 2**15 - 1, 1) == LO
    assert L.wr_fx_mulk(HI, 2**15 - 1, 16) == round_half_up(Fraction(HI * (2**15 - 1), 2**16))
    assert L.wr_fx_add(HI, 1) == HI and L.wr_fx_sub(LO, 1) == LO and L.wr_fx_neg(LO) == HI
