#include <gtest/gtest.h>

#include "kestrel/common/error.h"
#include "kestrel/common/parameters.h"

namespace kestrel {
namespace {

std::string error_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Parameters, TypedAccessWithDefaults) {
  const Parameters p = Parameters::from_string("rate: 20\nname: cam\nflag: true\nlist: [1, 2.5]\n", "cfg.yaml");
  EXPECT_DOUBLE_EQ(p.get_double("rate", 0), 20);
  EXPECT_EQ(p.get_int("rate", 0), 20);
  EXPECT_EQ(p.get_string("name", ""), "cam");
  EXPECT_TRUE(p.get_bool("flag", false));
  EXPECT_EQ(p.get_doubles("list", {}), (std::vector<double>{1, 2.5}));
  EXPECT_DOUBLE_EQ(p.get_double("absent", 7.5), 7.5);
  EXPECT_NO_THROW(p.reject_unknown());
}

TEST(Parameters, WrongTypeNamesFileLineAndKey) {
  const Parameters p = Parameters::from_string("a: 1\nrate: fast\n", "cfg.yaml");
  EXPECT_EQ(error_of([&] { p.get_double("rate", 0); }), "cfg.yaml:2: rate: expected a number, got 'fast'");
}

TEST(Parameters, OutOfRange) {
  const Parameters p = Parameters::from_string("rate: -3\n", "cfg.yaml");
  EXPECT_NE(error_of([&] { p.get_double("rate", 1, 0, 100); }).find("cfg.yaml:1: rate: value -3 out of range"),
            std::string::npos);
}

TEST(Parameters, UnknownKeyRejected) {
  const Parameters p = Parameters::from_string("rate: 3\nrat: 4\n", "cfg.yaml");
  p.get_double("rate", 0);
  EXPECT_EQ(error_of([&] { p.reject_unknown(); }), "cfg.yaml:2: rat: unknown parameter");
}

TEST(Parameters, NestedScopeInMessages) {
  const Parameters p = Parameters::from_string("outer:\n  inner: x\n", "f.yaml");
  const Parameters c = p.child("outer");
  EXPECT_EQ(error_of([&] { c.get_int("inner", 0); }), "f.yaml:2: outer.inner: expected an integer, got 'x'");
}

TEST(Parameters, SyntaxErrorHasLine) {
  const std::string e = error_of([] { Parameters::from_string("a: [1, 2\nb: 3\n", "bad.yaml"); });
  EXPECT_NE(e.find("bad.yaml:"), std::string::npos) << e;
  EXPECT_NE(e.find("YAML syntax error"), std::string::npos) << e;
}

TEST(Parameters, ChoicesAndNonFinite) {
  const Parameters p = Parameters::from_string("mode: fastest\nx: .nan\n", "f.yaml");
  EXPECT_NE(error_of([&] { p.get_choice("mode", "a", {"a", "b"}); }).find("'fastest' is not one of a|b"),
            std::string::npos);
  EXPECT_NE(error_of([&] { p.get_double("x", 0); }).find("must be finite"), std::string::npos);
}

TEST(Parameters, MissingFile) {
  EXPECT_NE(error_of([] { Parameters::from_file("/nonexistent/x.yaml"); }).find("/nonexistent/x.yaml: cannot open"),
            std::string::npos);
}

}  // namespace
}  // namespace kestrel
