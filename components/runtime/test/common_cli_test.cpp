#include <gtest/gtest.h>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"

namespace kestrel::cli {
namespace {

TEST(Args, OptionsFlagsAndPositionals) {
  Args a({"--left", "l.png", "--json", "--max-disp=64", "input"}, {"json"});
  EXPECT_EQ(a.get("left"), "l.png");
  EXPECT_TRUE(a.flag("json"));
  EXPECT_EQ(a.get_int("max-disp", 0), 64);
  ASSERT_EQ(a.positionals().size(), 1u);
  EXPECT_EQ(a.positionals()[0], "input");
  EXPECT_NO_THROW(a.reject_unknown());
}

TEST(Args, UnknownOptionAndBadNumbers) {
  Args a({"--lefft", "x", "--n", "abc", "--pose", "1,2"});
  EXPECT_THROW(a.get_int("n", 0), UsageError);
  EXPECT_THROW(a.get_doubles("pose", 3), UsageError);
  EXPECT_THROW(a.reject_unknown(), UsageError);
  EXPECT_THROW(Args({"--needs-value"}), UsageError);
}

TEST(CommandRegistry, LongestPrefixWins) {
  static CommandRegistrar a("zz-test", "", "", [](const std::vector<std::string>&) { return 1; });
  static CommandRegistrar b("zz-test sub", "", "", [](const std::vector<std::string>& v) { return (int)v.size(); });
  size_t consumed = 0;
  const Command* c = CommandRegistry::instance().find({"zz-test", "sub", "x"}, &consumed);
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->path, "zz-test sub");
  EXPECT_EQ(consumed, 2u);
}

TEST(RunGuarded, MapsErrorsToExitCodes) {
  EXPECT_EQ(run_guarded([]() -> int { throw UsageError("x"); }), kUsage);
  EXPECT_EQ(run_guarded([]() -> int { throw InputError("f", "k", "bad"); }), kBadInput);
  EXPECT_EQ(run_guarded([]() -> int { throw std::runtime_error("boom"); }), kFailure);
  EXPECT_EQ(run_guarded([] { return 0; }), kOk);
}

}  // namespace
}  // namespace kestrel::cli
