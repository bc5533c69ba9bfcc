// The quiet-machine record of bench (mpm/harness/quiet.hpp): /proc/stat's aggregate line,
// other processes' CPU time between two snapshots, and the note. tests/test_cli.py runs
// bench beside a busy process and checks that --require-quiet fails the run.
#include <gtest/gtest.h>

#include "mpm/harness/quiet.hpp"

namespace {

TEST(Quiet, ParsesTheAggregateCpuLine) {
  const char* stat =
      "cpu  100 20 30 5000 7 3 2 40 0 0\ncpu0 50 10 15 2500 3 1 1 20 0 0\nintr 12345\n";
  const auto t = mpm::parse_proc_stat(stat, 100);
  ASSERT_TRUE(t);
  EXPECT_DOUBLE_EQ(t->busy_s, (100 + 20 + 30 + 3 + 2) / 100.0);  // user nice system irq softirq
  EXPECT_DOUBLE_EQ(t->steal_s, 0.4);
  EXPECT_FALSE(mpm::parse_proc_stat("cpu0 1 2 3 4 5 6 7 8\n", 100)) << "no aggregate line";
  EXPECT_FALSE(mpm::parse_proc_stat("cpu  1 2\n", 100)) << "truncated";
}

TEST(Quiet, OthersAreBusyTimeLessOurOwn) {
  mpm::CpuSnapshot a, b;
  a.ok = b.ok = true;
  a.wall_s = 10, b.wall_s = 20;  // 10 s of wall time
  a.busy_s = 100, b.busy_s = 112;  // 12 CPU-seconds busy in all
  a.own_s = 1, b.own_s = 11;     // 10 of them ours
  a.steal_s = 5, b.steal_s = 5.5;
  a.load1 = 1.0, b.load1 = 1.25;
  const mpm::Quiet q = mpm::quiet_between(a, b);
  ASSERT_TRUE(q.measured);
  EXPECT_DOUBLE_EQ(q.other_cores, 0.2);
  EXPECT_DOUBLE_EQ(q.steal_cores, 0.05);
  EXPECT_TRUE(q.noisy());
  EXPECT_FALSE(q.noisy(0.25));
  EXPECT_EQ(q.note().rfind("NOISY: other processes took 0.20 cores", 0), 0u) << q.note();
  b.busy_s = 109.5;  // ticks rounding below our own time: no negative share
  EXPECT_DOUBLE_EQ(mpm::quiet_between(a, b).other_cores, 0.0);
  EXPECT_EQ(mpm::quiet_between(a, b).note().rfind("quiet:", 0), 0u);
  b.ok = false;
  EXPECT_FALSE(mpm::quiet_between(a, b).measured);
  EXPECT_FALSE(mpm::quiet_between(a, b).noisy());
}

TEST(Quiet, SnapshotOfThisMachine) {
  const mpm::CpuSnapshot s = mpm::cpu_snapshot();
  ASSERT_TRUE(s.ok) << "/proc/stat and /proc/loadavg are readable on Linux";
  EXPECT_GT(s.busy_s, 0);
  EXPECT_GE(s.load1, 0);
  EXPECT_GT(s.wall_s, 0);
}

}  // namespace
