// The registry: names follow the grammar, metadata is consistent, every scheme has its
// reference, and bad names are refused with the list of valid ones.
#include <gtest/gtest.h>

#include <regex>

#include "mpm/harness/errors.hpp"
#include "mpm/transfer.hpp"

namespace {

TEST(Registry, EverySchemeAndOrderHasADoubleReference) {
  for (const mpm::VariantInfo* v : mpm::variants()) {
    const mpm::VariantInfo& r = mpm::reference_for(*v);
    EXPECT_EQ(r.precision, mpm::Precision::f64) << v->name;
    EXPECT_EQ(r.isa, mpm::Isa::x86_64) << v->name;
    EXPECT_EQ(r.scheme, v->scheme) << v->name;
    EXPECT_EQ(r.order, v->order) << v->name;
    EXPECT_TRUE(v->order == 2 || v->order == 3 || v->order == mpm::kCompactOrder) << v->name;
    // The kernel is spelled in the name: -cubic for 3, -ck for the compact kernel, nothing
    // for the quadratic default.
    EXPECT_EQ(std::string(v->name).find("-cubic") != std::string::npos, v->order == 3) << v->name;
    EXPECT_EQ(std::string(v->name).find("-ck") != std::string::npos, v->order == mpm::kCompactOrder) << v->name;
  }
}

// Grammar (README "Variant names"): IMPL-SCHEME[-QUALIFIER...], the scheme spelled in the name.
TEST(Registry, NamesFollowTheGrammar) {
  const std::regex grammar("([a-z0-9]+)-(mls|apic|pic|polypic)(-[a-z0-9]+)*");
  ASSERT_GE(mpm::variants().size(), 5u);
  for (const mpm::VariantInfo* v : mpm::variants()) {
    std::cmatch m;
    ASSERT_TRUE(std::regex_match(v->name, m, grammar)) << v->name;
    EXPECT_EQ(m[1].str(), v->impl) << v->name;
    EXPECT_EQ(m[2].str(), mpm::to_string(v->scheme)) << v->name;
    EXPECT_NE(std::string(v->summary), "") << v->name;
  }
}

TEST(Registry, SelectAllOneAndLists) {
  EXPECT_EQ(mpm::select_variants("all").size(), mpm::variants().size());
  EXPECT_EQ(mpm::select_variants("ref-mls").size(), 1u);
  EXPECT_EQ(mpm::select_variants("ref-mls,ref-apic,ref-mls").size(), 2u);
}

TEST(Registry, UnknownNameListsValidOnes) {
  try {
    mpm::select_variants("ref-mls,avx9-mls");
    FAIL() << "no exception";
  } catch (const mpm::UsageError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'avx9-mls'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("ref-apic"), std::string::npos) << msg;
    EXPECT_NE(msg.find("scalar-mls"), std::string::npos) << msg;
  }
  EXPECT_THROW(mpm::select_variants(""), mpm::UsageError);
}

TEST(Registry, BaselineIsAvailableOnlyWhereItsIsaIs) {
  const mpm::VariantInfo* b = mpm::find_variant("baseline-apic");
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(mpm::available(*b), mpm::isa_available(mpm::Isa::avx2));
}

}  // namespace
