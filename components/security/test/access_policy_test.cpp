#include <gtest/gtest.h>

#include "kestrel/security/access_policy.h"

namespace sec = kestrel::security;

namespace {
size_t count(const std::string& s, const std::string& needle) {
  size_t n = 0;
  for (size_t p = s.find(needle); p != std::string::npos; p = s.find(needle, p + 1)) ++n;
  return n;
}
std::string grant_of(const std::string& xml, const std::string& name) {
  const size_t a = xml.find("<grant name=\"" + name + "\">");
  if (a == std::string::npos) return "";
  return xml.substr(a, xml.find("</grant>", a) - a);
}
}  // namespace

TEST(AccessPolicy, DefaultRolesSeparateReadingFromCommanding) {
  const auto roles = sec::default_roles();
  ASSERT_EQ(roles.size(), 3u);
  const std::string xml = sec::permissions_xml(roles, {0, 230}, "2026-01-01T00:00:00", "2027-01-01T00:00:00");
  const std::string onboard = grant_of(xml, "onboard"), viewer = grant_of(xml, "ground-viewer"),
                    op = grant_of(xml, "ground-operator");
  ASSERT_FALSE(onboard.empty());
  ASSERT_FALSE(viewer.empty());
  ASSERT_FALSE(op.empty());
  EXPECT_NE(onboard.find("<publish><topics><topic>*</topic>"), std::string::npos);
  EXPECT_EQ(viewer.find("<publish>"), std::string::npos) << "a viewer must not be granted any write";
  EXPECT_NE(viewer.find("<subscribe><topics><topic>*</topic>"), std::string::npos);
  EXPECT_NE(op.find("<publish><topics><topic>rt/goal_pose</topic></topics></publish>"), std::string::npos);
  EXPECT_EQ(count(xml, "<default>DENY</default>"), 3u);
  EXPECT_NE(viewer.find("<subject_name>C=NL,O=Kestrel,CN=ground-viewer</subject_name>"), std::string::npos);
  EXPECT_NE(xml.find("<min>0</min><max>230</max>"), std::string::npos);
  EXPECT_NE(xml.find("<not_after>2027-01-01T00:00:00</not_after>"), std::string::npos);
}

TEST(AccessPolicy, GovernanceClosesTheDomainAndSelectsProtection) {
  const std::string enc = sec::governance_xml({5, 9}, sec::Protection::kEncrypt);
  EXPECT_NE(enc.find("<allow_unauthenticated_participants>false<"), std::string::npos);
  EXPECT_NE(enc.find("<enable_join_access_control>true<"), std::string::npos);
  EXPECT_NE(enc.find("<enable_write_access_control>true<"), std::string::npos);
  EXPECT_NE(enc.find("<enable_read_access_control>true<"), std::string::npos);
  EXPECT_NE(enc.find("<data_protection_kind>ENCRYPT<"), std::string::npos);
  EXPECT_NE(enc.find("<min>5</min><max>9</max>"), std::string::npos);
  const std::string none = sec::governance_xml({0, 230}, sec::Protection::kNone);
  EXPECT_NE(none.find("<data_protection_kind>NONE<"), std::string::npos);
  EXPECT_NE(none.find("<discovery_protection_kind>SIGN<"), std::string::npos);
  EXPECT_NE(sec::governance_xml({0, 1}, sec::Protection::kSign).find("<metadata_protection_kind>SIGN<"),
            std::string::npos);
}

TEST(AccessPolicy, SelectRolesAndProtectionNames) {
  const auto r = sec::select_roles("ground-operator,onboard");
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].name, "ground-operator");
  EXPECT_THROW(sec::select_roles("onboard,pilot"), std::invalid_argument);
  EXPECT_THROW(sec::select_roles("onboard,onboard"), std::invalid_argument);
  EXPECT_THROW(sec::select_roles(""), std::invalid_argument);
  EXPECT_EQ(sec::parse_protection("sign"), sec::Protection::kSign);
  EXPECT_THROW(sec::parse_protection("aes"), std::invalid_argument);
  EXPECT_EQ(sec::openssl_subject(r[1]), "/C=NL/O=Kestrel/CN=onboard");
}

TEST(AccessPolicy, SecurityConfigIsInsertedIntoTheBaseDomain) {
  const std::string base =
      "<CycloneDDS><Domain Id=\"any\"><General><AllowMulticast>false</AllowMulticast></General></Domain></CycloneDDS>";
  sec::IdentityFiles f{"/k/ca.pem", "/k/r/cert.pem", "/k/r/key.pem", "/k/ca.pem", "/k/g.p7s", "/k/p.p7s"};
  const std::string out = sec::cyclone_security_config(base, f);
  const size_t security = out.find("<Security>"), general = out.find("<General>"), end = out.find("</Domain>");
  ASSERT_NE(security, std::string::npos);
  EXPECT_LT(general, security);
  EXPECT_LT(security, end);
  EXPECT_NE(out.find("<PrivateKey>file:/k/r/key.pem</PrivateKey>"), std::string::npos);
  EXPECT_NE(out.find("<Permissions>file:/k/p.p7s</Permissions>"), std::string::npos);
  EXPECT_THROW(sec::cyclone_security_config("<CycloneDDS/>", f), std::invalid_argument);
  EXPECT_THROW(sec::cyclone_security_config(out, f), std::invalid_argument);  // already secured
}
