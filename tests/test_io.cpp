// File formats (docs/design.md §6): the particle CSV round-trips exactly and bad files are refused
// with the file, line and column in the message; the scene file is read strictly.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "mpm/harness/errors.hpp"
#include "mpm/harness/particle_io.hpp"
#include "mpm/harness/scene.hpp"
#include "mpm/harness/scene_file.hpp"

namespace {

namespace fs = std::filesystem;

class Files : public testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("mpm_test_io_" + std::to_string(::getpid()) + "_" +
                                        testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }
  // The message of the UsageError that f throws ("" if none).
  template <class F>
  static std::string error_of(F&& f) {
    try {
      f();
    } catch (const mpm::UsageError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

const std::string kHeader = "x,y,z,vx,vy,vz,c00,c01,c02,c10,c11,c12,c20,c21,c22,f00,f01,f02,f10,f11,f12,f20,f21,f22,mass,volume";
const std::string kRow = "0.5,0.5,0.5,0,0,0,0,0,0,0,0,0,0,0,0,1,0,0,0,1,0,0,0,1,1e-3,1e-6";

TEST_F(Files, CsvRoundTripsExactly) {
  mpm::LatticeSpec spec;
  spec.cell_lo = {3, 3, 3};
  spec.cell_hi = {5, 5, 6};
  spec.arrangement = mpm::Arrangement::shuffled;
  mpm::Particles<double> ps = mpm::make_lattice(spec, 0.1);
  mpm::randomize_state(ps, 3);
  ps.v(0)[0] = 1.0 / 3.0;
  ps.v(1)[0] = 1e-300;
  ps.v(2)[0] = -0.0;
  const fs::path f = dir_ / "p.csv";
  mpm::write_particle_csv(f, ps);
  const mpm::Particles<double> back = mpm::read_particle_csv(f);
  ASSERT_EQ(back.size(), ps.size());
  for (int k = 0; k < mpm::kNumFields; ++k)
    for (std::size_t i = 0; i < ps.size(); ++i) ASSERT_EQ(back.field(k)[i], ps.field(k)[i]) << mpm::kFieldNames[k] << i;
  std::ifstream in(f);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, kHeader);
  EXPECT_FALSE(fs::exists(f.string() + ".tmp-" + std::to_string(::getpid())));
}

TEST_F(Files, CsvColumnsInAnyOrder) {
  const fs::path f = write("p.csv", "volume,mass," + kHeader.substr(0, kHeader.size() - 12) + "\n1e-6,1e-3," +
                                        kRow.substr(0, kRow.size() - 10) + "\n");
  const auto ps = mpm::read_particle_csv(f);
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps.mass()[0], 1e-3);
  EXPECT_EQ(ps.volume()[0], 1e-6);
}

TEST_F(Files, CsvMissingColumnNamed) {
  const fs::path f = write("p.csv", kHeader.substr(0, kHeader.size() - 7) + "\n" + kRow.substr(0, kRow.size() - 5) + "\n");
  const std::string msg = error_of([&] { mpm::read_particle_csv(f); });
  EXPECT_NE(msg.find(":1:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing column 'volume'"), std::string::npos) << msg;
}

TEST_F(Files, CsvNonNumberNamesLineAndColumn) {
  std::string bad = kRow;
  bad.replace(bad.find("1e-3"), 4, "heavy");
  const fs::path f = write("p.csv", kHeader + "\n" + kRow + "\n" + bad + "\n");
  const std::string msg = error_of([&] { mpm::read_particle_csv(f); });
  EXPECT_NE(msg.find("p.csv:3:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'mass'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'heavy'"), std::string::npos) << msg;
}

TEST_F(Files, CsvShortRowNamesLine) {
  const fs::path f = write("p.csv", kHeader + "\n" + kRow + "\n" + kRow + "\n0.5,0.5\n");
  const std::string msg = error_of([&] { mpm::read_particle_csv(f); });
  EXPECT_NE(msg.find("p.csv:4: short row: 2 values, expected 26"), std::string::npos) << msg;
}

TEST_F(Files, CsvRejectsNanAndEmpty) {
  std::string bad = kRow;
  bad.replace(0, 3, "nan");
  EXPECT_NE(error_of([&] { mpm::read_particle_csv(write("a.csv", kHeader + "\n" + bad + "\n")); }).find(":2:"), std::string::npos);
  EXPECT_NE(error_of([&] { mpm::read_particle_csv(write("b.csv", "")); }), "");
  EXPECT_NE(error_of([&] { mpm::read_particle_csv(write("c.csv", kHeader + "\n")); }).find("no particles"), std::string::npos);
  EXPECT_NE(error_of([&] { mpm::read_particle_csv(dir_ / "missing.csv"); }).find("cannot open"), std::string::npos);
}

TEST_F(Files, BadParticleFound) {
  mpm::Particles<double> ps = mpm::read_particle_csv(write("p.csv", kHeader + "\n" + kRow + "\n" + kRow + "\n"));
  mpm::Domain d;
  EXPECT_FALSE(mpm::find_bad_particle(ps, d));
  ps.x(1)[1] = 1.5;
  auto bad = mpm::find_bad_particle(ps, d);
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->index, 1u);
  EXPECT_NE(bad->what.find("outside the domain"), std::string::npos);
  ps.x(1)[1] = 0.5;
  ps.F(2, 2)[0] = std::numeric_limits<double>::infinity();
  bad = mpm::find_bad_particle(ps, d);
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->index, 0u);
  EXPECT_NE(bad->what.find("f22 = inf"), std::string::npos) << bad->what;
}

// The jp column (docs/design.md §9): optional on input, 1 where it is absent; read as given where it
// is present (any column order); a jp that is not positive or not finite is refused with
// the file, line and column; written only when asked (simulate does for snow and sand), and
// then it round-trips exactly.
TEST_F(Files, CsvJpColumnIsOptionalAndDefaultsToOne) {
  const auto ps = mpm::read_particle_csv(write("p.csv", kHeader + "\n" + kRow + "\n" + kRow + "\n"));
  ASSERT_EQ(ps.size(), 2u);
  EXPECT_EQ(ps.jp()[0], 1.0);
  EXPECT_EQ(ps.jp()[1], 1.0);
  const auto withjp = mpm::read_particle_csv(write("q.csv", "jp," + kHeader + "\n0.75," + kRow + "\n1.5," + kRow + "\n"));
  ASSERT_EQ(withjp.size(), 2u);
  EXPECT_EQ(withjp.jp()[0], 0.75);
  EXPECT_EQ(withjp.jp()[1], 1.5);
  EXPECT_EQ(withjp.mass()[1], 1e-3);  // the other columns are still found by name
}

TEST_F(Files, CsvJpMustBePositiveAndFinite) {
  for (const char* bad : {"0", "-0.5", "-0", "nan", "inf", "-inf", "1e999", "", "one"}) {
    const fs::path f = write("p.csv", kHeader + ",jp\n" + kRow + ",1\n" + kRow + "," + bad + "\n");
    const std::string msg = error_of([&] { mpm::read_particle_csv(f); });
    EXPECT_NE(msg.find("p.csv:3:"), std::string::npos) << "jp = '" << bad << "': " << msg;
    EXPECT_NE(msg.find("'jp'"), std::string::npos) << "jp = '" << bad << "': " << msg;
  }
  // The smallest positive double is a valid (if odd) jp.
  const auto ps = mpm::read_particle_csv(write("q.csv", kHeader + ",jp\n" + kRow + ",5e-324\n"));
  EXPECT_EQ(ps.jp()[0], 5e-324);
  // A jp column twice is refused like any other.
  const std::string msg = error_of([&] { mpm::read_particle_csv(write("r.csv", kHeader + ",jp,jp\n" + kRow + ",1,1\n")); });
  EXPECT_NE(msg.find("column 'jp' appears twice"), std::string::npos) << msg;
}

TEST_F(Files, CsvJpRoundTripsWhenWritten) {
  mpm::LatticeSpec spec;
  spec.cell_lo = {3, 3, 3};
  spec.cell_hi = {4, 5, 5};
  mpm::Particles<double> ps = mpm::make_lattice(spec, 0.1);
  mpm::randomize_state(ps, 5);
  for (std::size_t i = 0; i < ps.size(); ++i) ps.jp()[i] = 0.5 + 1.0 / double(3 + i);
  ps.jp()[0] = 1e-300;
  ps.jp()[1] = 0.1 + 0.2;  // 0.30000000000000004: needs all 17 digits
  const fs::path f = dir_ / "p.csv";
  mpm::write_particle_csv(f, ps, /*with_jp=*/true);
  {
    std::ifstream in(f);
    std::string header;
    std::getline(in, header);
    EXPECT_EQ(header, kHeader + ",jp");
  }
  const mpm::Particles<double> back = mpm::read_particle_csv(f);
  ASSERT_EQ(back.size(), ps.size());
  for (int k = 0; k < mpm::kNumFields; ++k)
    for (std::size_t i = 0; i < ps.size(); ++i) ASSERT_EQ(back.field(k)[i], ps.field(k)[i]) << mpm::kFieldNames[k] << i;
  // Without with_jp the column is left out, and reading back gives jp = 1.
  mpm::write_particle_csv(f, ps);
  {
    std::ifstream in(f);
    std::string header;
    std::getline(in, header);
    EXPECT_EQ(header, kHeader);
  }
  const mpm::Particles<double> plain = mpm::read_particle_csv(f);
  for (std::size_t i = 0; i < ps.size(); ++i) ASSERT_EQ(plain.jp()[i], 1.0) << i;
}

const std::string kScene = R"([grid]
dx = 0.05
origin = [0.0, 0.0, 0.0]
size = [1.0, 1.0, 1.0]
[time]
dt = 1e-4
steps = 5
[material]
model = "linear"
E = 1e4
nu = 0.3
density = 400
[effects]
gravity = [0.0, -9.8, 0.0]
boundary = "slip"
[particles]
lattice = { lower = [0.3, 0.3, 0.3], upper = [0.5, 0.6, 0.7], per_cell = 8 }
)";

TEST_F(Files, SceneReadsEveryKey) {
  const mpm::SceneFile s = mpm::read_scene_file(write("s.toml", kScene));
  EXPECT_EQ(s.params.dx, 0.05);
  EXPECT_EQ(s.params.dt, 1e-4);
  EXPECT_EQ(s.steps, 5);
  EXPECT_EQ(s.params.E, 1e4);
  EXPECT_EQ(s.params.effects.boundary, mpm::Boundary::slip);
  EXPECT_TRUE(s.params.effects.gravity);
  ASSERT_TRUE(s.lattice);
  EXPECT_EQ(s.lattice->cell_lo[0], 6);
  EXPECT_EQ(s.lattice->cell_hi[2], 14);
  EXPECT_EQ(s.lattice->per_axis, 2);
}

TEST_F(Files, SceneWithoutEffectsHasNone) {
  std::string text = kScene;
  text.replace(text.find("[effects]"), text.find("[particles]") - text.find("[effects]"), "");
  const mpm::SceneFile s = mpm::read_scene_file(write("s.toml", text));
  EXPECT_FALSE(s.params.effects.gravity);
  EXPECT_EQ(s.params.effects.boundary, mpm::Boundary::none);
}

TEST_F(Files, SceneFileResolvedAgainstSceneFolder) {
  std::string text = kScene;
  text.replace(text.find("lattice = {"), std::string::npos, "file = \"parts.csv\"\n");
  const mpm::SceneFile s = mpm::read_scene_file(write("s.toml", text));
  ASSERT_TRUE(s.particle_file);
  EXPECT_EQ(*s.particle_file, dir_ / "parts.csv");
}

TEST_F(Files, SceneErrorsNameTheKey) {
  auto msg_for = [&](const std::string& from, const std::string& to) {
    std::string text = kScene;
    text.replace(text.find(from), from.size(), to);
    return error_of([&] { mpm::read_scene_file(write("s.toml", text)); });
  };
  std::string m = msg_for("nu = 0.3", "nu = 0.3\nyoung = 5");
  EXPECT_NE(m.find("s.toml:12: unknown key 'young' in [material]"), std::string::npos) << m;
  m = msg_for("E = 1e4", "E = \"soft\"");
  EXPECT_NE(m.find("[material] E: expected a number, got a string"), std::string::npos) << m;
  EXPECT_NE(m.find(":10:"), std::string::npos) << m;
  m = msg_for("steps = 5", "steps = 2.5");
  EXPECT_NE(m.find("[time] steps: expected an integer"), std::string::npos) << m;
  m = msg_for("boundary = \"slip\"", "boundary = \"bouncy\"");
  EXPECT_NE(m.find("valid: slip, sticky, none"), std::string::npos) << m;
  m = msg_for("dx = 0.05\n", "");
  EXPECT_NE(m.find("[grid] dx: missing"), std::string::npos) << m;
  m = msg_for("[effects]", "[effect]");
  EXPECT_NE(m.find("unknown key 'effect'"), std::string::npos) << m;
  m = msg_for("gravity = [0.0, -9.8, 0.0]", "gravity = [0.0, -9.8]");
  EXPECT_NE(m.find("gravity: expected an array of 3 numbers"), std::string::npos) << m;
  m = msg_for("per_cell = 8", "per_cell = 6");
  EXPECT_NE(m.find("must be a cube"), std::string::npos) << m;
  m = msg_for("dt = 1e-4", "dt = = 1");
  EXPECT_NE(m.find("s.toml:6:"), std::string::npos) << m;
  m = msg_for("model = \"linear\"", "model = \"neo-hookean\"");
  EXPECT_NE(m.find("unknown model 'neo-hookean'"), std::string::npos) << m;
}

}  // namespace
