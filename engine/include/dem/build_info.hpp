// What the engine library that runs was compiled for.
#pragma once

namespace dem {

// The x86-64 level the engine's code was compiled for, from the compiler's own macros:
// "x86-64-v4" (AVX-512 F, BW, CD, DQ, VL), "x86-64-v3" (AVX2, FMA, BMI2), "x86-64-v2" (SSE4.2,
// POPCNT) or "x86-64" (the baseline). A native build reports the level its machine reached; a
// dispatching one (DEM_SIMD=dispatch) the build the dynamic loader chose for this CPU.
const char* instruction_set();

}  // namespace dem
