#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "kestrel/common/error.h"
#include "kestrel/security/keystore.h"

namespace fs = std::filesystem;
namespace sec = kestrel::security;

namespace {

bool have_openssl() { return std::system("openssl version >/dev/null 2>&1") == 0; }

std::string shell(const std::string& cmd, int* rc) {
  std::string out;
  std::unique_ptr<FILE, int (*)(FILE*)> p(popen((cmd + " 2>&1").c_str(), "r"), pclose);
  char buf[512];
  while (p && fgets(buf, sizeof buf, p.get())) out += buf;
  *rc = pclose(p.release());
  return out;
}

class Keystore : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!have_openssl()) GTEST_SKIP() << "the openssl command is not installed";
    dir_ = fs::temp_directory_path() / ("kestrel_keystore_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    options_.base_config_path = "config/cyclonedds/loopback.xml";
    options_.validity_days = 30;
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path dir_;
  sec::KeystoreOptions options_;
};

}  // namespace

TEST_F(Keystore, CertificatesAndSignedPoliciesVerifyAgainstTheCa) {
  const auto result = sec::create_keystore(dir_.string(), options_);
  ASSERT_EQ(result.role_configs.size(), 3u);
  int rc = 0;
  for (const auto& role : options_.roles) {
    const fs::path cert = dir_ / role.name / "cert.pem", key = dir_ / role.name / "key.pem";
    const std::string v = shell("openssl verify -CAfile " + (dir_ / "ca.pem").string() + " " + cert.string(), &rc);
    EXPECT_EQ(rc, 0) << v;
    const std::string subject = shell("openssl x509 -noout -subject -nameopt RFC2253 -in " + cert.string(), &rc);
    EXPECT_NE(subject.find("CN=" + role.name + ",O=Kestrel,C=NL"), std::string::npos) << subject;
    struct stat st {};
    ASSERT_EQ(::stat(key.c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0077, 0u) << key << " is readable by others";
    std::ifstream config(dir_ / (role.name + ".xml"));
    std::stringstream text;
    text << config.rdbuf();
    EXPECT_NE(text.str().find("<IdentityCertificate>file:" + cert.string() + "<"), std::string::npos);
    EXPECT_NE(text.str().find("<NetworkInterface name=\"lo\"/>"), std::string::npos) << "base settings kept";
  }
  for (const char* doc : {"governance", "permissions"}) {
    const std::string v = shell("openssl smime -verify -in " + (dir_ / (std::string(doc) + ".p7s")).string() +
                                    " -CAfile " + (dir_ / "ca.pem").string() + " -out /dev/null",
                                &rc);
    EXPECT_EQ(rc, 0) << doc << ": " << v;
  }
}

TEST_F(Keystore, RefusesToOverwriteUnlessForcedAndRejectsABadBase) {
  sec::create_keystore(dir_.string(), options_);
  EXPECT_THROW(sec::create_keystore(dir_.string(), options_), std::runtime_error);
  options_.overwrite = true;
  EXPECT_NO_THROW(sec::create_keystore(dir_.string(), options_));

  const fs::path other = dir_ / "second";
  options_.base_config_path = (dir_ / "missing.xml").string();
  EXPECT_THROW(sec::create_keystore(other.string(), options_), kestrel::InputError);
  {
    std::ofstream(dir_ / "nodomain.xml") << "<CycloneDDS></CycloneDDS>";
  }
  options_.base_config_path = (dir_ / "nodomain.xml").string();
  try {
    sec::create_keystore(other.string(), options_);
    FAIL() << "a base without <Domain> was accepted";
  } catch (const kestrel::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("nodomain.xml"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(other / "ca.pem")) << "nothing may be written for a bad base";
}
