#include "lookup.h"

namespace wrist {

Tables default_tables() {
    Tables t;
    t.tanh = gen::kTanhTable;
    t.dl = gen::kDlTable;
    t.tmb = gen::kTmbTable;
    t.dl_half = gen::kDlHalf;
    t.tmb_half = gen::kTmbHalf;
    return t;
}

Angle tmb_angle(Force f, const Tables& t) {
    constexpr int SH = 24 - gen::kTmbShift;  // raw force units per table cell = 2^SH
    const int32_t half = static_cast<int32_t>(t.tmb_half);
    const int32_t span = (half * 2) << SH;
    int32_t p = sat_add32(f.raw, half << SH);
    p = clamp32(p, 0, span - 1);
    const int16_t i = static_cast<int16_t>(p >> SH);
    const int16_t fr = static_cast<int16_t>(sar32<SH - 15>(p & ((int32_t{1} << SH) - 1)));  // Q15
    const int32_t t0 = rd_i32(&t.tmb[i]);
    const int32_t t1 = rd_i32(&t.tmb[i + 1]);
    return Angle{t0 + mulk_raw<15>(t1 - t0, fr)};
}

}  // namespace wrist
