// The hardware-FLOP path of bench's CSV (mpm/harness/hw_flops.hpp) with fake readings, since
// this machine has no counters: event weights, the event list of a likwid event set or group
// file, the FLOPs per particle a reading gives, and the CSV field. tests/test_cli.py runs
// bench itself with MPM_LIKWID_FAKE_READING and checks the column.
#include <gtest/gtest.h>

#include "mpm/harness/errors.hpp"
#include "mpm/harness/hw_flops.hpp"

namespace {

TEST(HwFlops, EventWeights) {
  EXPECT_EQ(mpm::flop_weight("FP_ARITH_INST_RETIRED_SCALAR_SINGLE"), 1);
  EXPECT_EQ(mpm::flop_weight("FP_ARITH_INST_RETIRED_128B_PACKED_SINGLE"), 4);
  EXPECT_EQ(mpm::flop_weight("FP_ARITH_INST_RETIRED_256B_PACKED_SINGLE"), 8);
  EXPECT_EQ(mpm::flop_weight("FP_ARITH_INST_RETIRED_512B_PACKED_SINGLE"), 16);
  EXPECT_EQ(mpm::flop_weight("FP_ARITH_INST_RETIRED_256B_PACKED_DOUBLE"), 4);
  EXPECT_EQ(mpm::flop_weight("FP_ARITH_INST_RETIRED_512B_PACKED_DOUBLE"), 8);
  EXPECT_EQ(mpm::flop_weight("RETIRED_SSE_AVX_FLOPS_ALL"), 1);
  EXPECT_EQ(mpm::flop_weight("INSTR_RETIRED_ANY"), 0);
  EXPECT_EQ(mpm::flop_weight("FP_ARITH_INST_RETIRED_256B_PACKED"), 0);
}

TEST(HwFlops, EventsOfAnExplicitSet) {
  const auto e = mpm::likwid_event_names(
      "FP_ARITH_INST_RETIRED_256B_PACKED_SINGLE:PMC0, INSTR_RETIRED_ANY:FIXC0,FP_ARITH_INST_RETIRED_SCALAR_SINGLE:PMC1:EDGEDETECT");
  ASSERT_EQ(e.size(), 3u);
  EXPECT_EQ(e[0], "FP_ARITH_INST_RETIRED_256B_PACKED_SINGLE");
  EXPECT_EQ(e[1], "INSTR_RETIRED_ANY");
  EXPECT_EQ(e[2], "FP_ARITH_INST_RETIRED_SCALAR_SINGLE");
  EXPECT_TRUE(mpm::likwid_event_names("FLOPS_SP|MEM").empty()) << "several groups: counts are of one of them only";
  EXPECT_TRUE(mpm::likwid_event_names("").empty());
}

TEST(HwFlops, EventsOfAGroupFile) {
  const char* group =
      "SHORT Single Precision MFLOP/s\n\nEVENTSET\nFIXC0 INSTR_RETIRED_ANY\nPMC0  FP_ARITH_INST_RETIRED_128B_PACKED_SINGLE\n"
      "PMC1  FP_ARITH_INST_RETIRED_SCALAR_SINGLE\r\nPMC2  FP_ARITH_INST_RETIRED_256B_PACKED_SINGLE\n\nMETRICS\nRuntime time\n";
  const auto e = mpm::likwid_event_names("FLOPS_SP", group);
  ASSERT_EQ(e.size(), 4u);
  EXPECT_EQ(e[0], "INSTR_RETIRED_ANY");
  EXPECT_EQ(e[2], "FP_ARITH_INST_RETIRED_SCALAR_SINGLE");
  EXPECT_EQ(e[3], "FP_ARITH_INST_RETIRED_256B_PACKED_SINGLE");
  EXPECT_TRUE(mpm::likwid_event_names("FLOPS_SP", "").empty()) << "no group file read";
}

TEST(HwFlops, ReadingToFlopsPerParticle) {
  const std::vector<std::string> e = {"INSTR_RETIRED_ANY", "FP_ARITH_INST_RETIRED_256B_PACKED_SINGLE",
                                      "FP_ARITH_INST_RETIRED_SCALAR_SINGLE"};
  // 3 calls of a region over 1000 particles: (8 * 30000 + 1 * 6000) / 3 / 1000 = 82
  const mpm::HwReading r{{1e9, 30000, 6000}, 3};
  const auto f = mpm::hw_flops_per_particle(e, r, 1000);
  ASSERT_TRUE(f);
  EXPECT_DOUBLE_EQ(*f, 82.0);
  EXPECT_EQ(mpm::hw_flops_field(f), "82");
  EXPECT_EQ(mpm::hw_flops_field(1.0 / 3.0), "0.333333");
  EXPECT_FALSE(mpm::hw_flops_per_particle({"INSTR_RETIRED_ANY"}, mpm::HwReading{{1e9}, 1}, 1000)) << "no FLOP event";
  EXPECT_FALSE(mpm::hw_flops_per_particle(e, std::nullopt, 1000));
  EXPECT_FALSE(mpm::hw_flops_per_particle(e, mpm::HwReading{{1, 2, 3}, 0}, 1000)) << "no call";
  EXPECT_EQ(mpm::hw_flops_field(std::nullopt), "");
}

TEST(HwFlops, FakeReadingParsesAndRejects) {
  const auto [e, c] = mpm::parse_fake_reading("FP_ARITH_INST_RETIRED_256B_PACKED_SINGLE=1e6, INSTR_RETIRED_ANY=5");
  ASSERT_EQ(e.size(), 2u);
  EXPECT_EQ(e[1], "INSTR_RETIRED_ANY");
  EXPECT_EQ(c[0], 1e6);
  EXPECT_THROW(mpm::parse_fake_reading("FP_ARITH_INST_RETIRED_SCALAR_SINGLE"), mpm::UsageError);
  EXPECT_THROW(mpm::parse_fake_reading("X=abc"), mpm::UsageError);
  EXPECT_THROW(mpm::parse_fake_reading("X=-1"), mpm::UsageError);
}

}  // namespace
