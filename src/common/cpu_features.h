// Run-time CPU feature tests for kernels that have an AVX2 clone next to the portable path (the
// build baseline is x86-64's SSE2). Each test runs once.
#pragma once

namespace sf {

#if defined(__x86_64__) && defined(__GNUC__)
inline bool cpuHasAvx2() {
  static const bool v = __builtin_cpu_supports("avx2");
  return v;
}
inline bool cpuHasAvx2Fma() {
  static const bool v = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return v;
}
#else
inline bool cpuHasAvx2() {
  return false;
}
inline bool cpuHasAvx2Fma() {
  return false;
}
#endif

} // namespace sf
