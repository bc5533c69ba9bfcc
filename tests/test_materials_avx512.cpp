// The F16 path of the materials (kernels/mpm/simd/simd_f16_ops.hpp under svd3.hpp and
// materials.hpp): sixteen particles at once, one per lane, must give what the scalar float
// code gives for each of them (to 1e-5 relative), as tests/test_materials_avx2.cpp checks
// F8, through the same checks (tests/material_lanes.hpp) with F16 and 16 lanes:
//   MaterialsAvx512.NumberOps:            each F16 operation of number_ops.hpp's set, per lane
//   SvdAvx512.MatchesScalarFloat:         Sigma, U and V on random F (U, V up to the sign
//                                         pairs that leave U Sigma V^T alone), and on a batch
//                                         of hard lanes: Sigma, polar R, U Sigma V^T = F
//   MaterialsAvx512.TauMatchesScalarFloat: every model's tau on 16 random F (4 of them
//                                         inverted) and on the hard lanes
//   MaterialsAvx512.ProjectionsMatchScalarFloat: snow's, sand's and fluid's projections
//   MaterialsAvx512.ParticleLoadsStores:  masked 16-lane loads and stores of ParticleState
// This file is compiled for baseline x86-64 with MPM_TARGET_AVX512 and MPM_TARGET_NS=avx512
// (tests/CMakeLists.txt), as test_materials_avx2.cpp is for AVX2: the checks are a region
// for the avx512 variants' instruction set, the TESTs baseline code that skip themselves on
// a processor without AVX-512 before they call into it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <vector>

#include "mpm/physics/materials/materials.hpp"
#include "mpm/simd/simd_f16_ops.hpp"
#include "mpm/physics/materials/svd3.hpp"
#include "mpm/particles.hpp"
#include "mpm/transfer.hpp"
#include "material_lanes.hpp"

namespace mpm {
MPM_TARGET_BEGIN
namespace material_tests {

using mpm::F16;
using mpm::Mat3;

// The lanes of F16 for tests/material_lanes.hpp.
struct F16Lanes {
  using V = F16;
  static constexpr int n = 16;
  static constexpr const char* name = "F16";
  static V load(const float* v) { return _mm512_loadu_ps(v); }
};
using material_lanes::lane;

// load_particles16 / store_particles16 with a mask of m lanes: the first m particles from
// i come in, lanes m..15 are zero; stores write exactly the first m particles' x, v, C, F
// (and jp when plastic) and leave the neighbours alone.
[[gnu::noinline]] void check_loads_stores() {
  const std::size_t n = 40;
  mpm::Particles<float> ps(n);
  auto value = [](int field, std::size_t p) { return float(field * 100 + int(p)) + 0.25f; };
  auto fields = [](mpm::Particles<float>& q) {
    std::vector<float*> f;
    for (int d = 0; d < 3; ++d) f.push_back(q.x(d)), f.push_back(q.v(d));
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) f.push_back(q.C(r, c)), f.push_back(q.F(r, c));
    f.push_back(q.jp());
    return f;
  };
  const std::vector<float*> fs = fields(ps);
  for (std::size_t k = 0; k < fs.size(); ++k)
    for (std::size_t p = 0; p < n; ++p) fs[k][p] = value(int(k), p);
  for (std::size_t p = 0; p < n; ++p) ps.mass()[p] = value(90, p), ps.volume()[p] = value(91, p);
  for (int m : {16, 9, 8, 1}) {
    const std::size_t i = 7;
    const __mmask16 mask = mpm::lane_mask16(m);
    const mpm::ParticleState<F16> p = mpm::load_particles16<true>(ps, i, mask);
    for (int l = 0; l < 16; ++l) {
      const float expect_x = l < m ? value(0, i + l) : 0.0f;
      EXPECT_EQ(lane(p.x[0], l), expect_x) << "m " << m << " lane " << l;
      EXPECT_EQ(lane(p.F(2, 1), l), l < m ? value(6 + 2 * 7 + 1, i + l) : 0.0f) << "m " << m << " lane " << l;
      EXPECT_EQ(lane(p.mass, l), l < m ? value(90, i + l) : 0.0f) << "m " << m << " lane " << l;
      EXPECT_EQ(lane(p.jp, l), l < m ? value(24, i + l) : 0.0f) << "m " << m << " lane " << l;
    }
    mpm::Particles<float> out(n);
    const std::vector<float*> fo = fields(out);
    for (float* f : fo)
      for (std::size_t q = 0; q < n; ++q) f[q] = -1.0f;
    mpm::store_particles16<true>(out, i, mask, p);
    for (std::size_t k = 0; k < fo.size(); ++k)
      for (std::size_t q = 0; q < n; ++q) {
        const bool inside = q >= i && q < i + std::size_t(m);
        EXPECT_EQ(fo[k][q], inside ? value(int(k), q) : -1.0f) << "m " << m << " field " << k << " particle " << q;
      }
  }
}

}  // namespace material_tests
MPM_TARGET_END
}  // namespace mpm

// The tests: baseline code that asks the processor before it calls into the region above.
namespace {

using namespace mpm::material_tests;

#define MPM_SKIP_WITHOUT_AVX512() \
  if (!mpm::isa_available(mpm::Isa::avx512)) GTEST_SKIP() << "processor lacks AVX-512 (F, VL, DQ, BW)"

MPM_MATERIAL_LANE_TESTS(MaterialsAvx512, SvdAvx512, F16Lanes, mpm::Isa::avx512, "processor lacks AVX-512 (F, VL, DQ, BW)")

TEST(MaterialsAvx512, ParticleLoadsStores) {
  MPM_SKIP_WITHOUT_AVX512();
  check_loads_stores();
}

}  // namespace
