#include <immintrin.h>
#include <chrono>
#include <cstdio>
#include <vector>
int main() {
  const int n = 1 << 10;  // 64 KiB per field... 26 fields -> L2 resident
  const int F = 25;
  std::vector<float> buf(size_t(n) * F + 64, 1.0f);
  __m256i full = _mm256_set1_epi32(-1);
  __m256 x = _mm256_set1_ps(2.0f);
  for (int mode = 0; mode < 3; ++mode) {
    double best = 1e9;
    for (int rep = 0; rep < 2000; ++rep) {
      auto t0 = std::chrono::steady_clock::now();
      for (int i = 0; i < n; i += 8)
        for (int f = 0; f < F; ++f) {
          float* p = buf.data() + size_t(f) * n + i;
          if (mode == 0) _mm256_maskstore_ps(p, full, x);
          else if (mode == 1) _mm256_storeu_ps(p, x);
          else { if (_mm256_movemask_ps(_mm256_castsi256_ps(full)) == 0xff) _mm256_storeu_ps(p, x); else _mm256_maskstore_ps(p, full, x); }
        }
      double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      best = std::min(best, dt);
      asm volatile("" ::: "memory");
    }
    std::printf("%s: %.2f ns per particle (25 fields), %.2f cycles-ish per store at 3 GHz\n", mode == 0 ? "maskstore" : mode == 1 ? "storeu" : "checked", best * 1e9 / n, best * 3e9 / (n / 8 * F));
  }
}
