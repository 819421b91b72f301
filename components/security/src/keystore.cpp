#include "kestrel/security/keystore.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "kestrel/common/error.h"

namespace fs = std::filesystem;

namespace kestrel::security {
namespace {

// Runs openssl without a shell (no quoting issues with subjects or paths) and returns its
// combined output; a non-zero exit becomes an error that quotes openssl.
std::string run_openssl(const std::string& openssl, const std::vector<std::string>& args, const fs::path& log_dir) {
  const fs::path log = log_dir / ".openssl.log";
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
    }
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(openssl.c_str()));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execvp(argv[0], argv.data());
    std::fprintf(stderr, "cannot run %s: %s\n", openssl.c_str(), std::strerror(errno));
    _exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  std::error_code ec;
  fs::remove(log, ec);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::string cmd = openssl;
    for (const auto& a : args) cmd += " " + a;
    throw std::runtime_error("security init: `" + cmd + "` failed (exit " +
                             std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + "): " + text.str());
  }
  return text.str();
}

void write_text(const fs::path& path, const std::string& text, mode_t mode = 0644) {
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out) throw std::runtime_error("cannot write " + path.string());
  }
  fs::permissions(path, static_cast<fs::perms>(mode));
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot read the base Cyclone DDS config");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string iso_utc(std::time_t t) {
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  return buf;
}

void make_key(const std::string& openssl, const fs::path& key, const fs::path& dir) {
  run_openssl(openssl, {"genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256", "-out", key.string()}, dir);
  fs::permissions(key, fs::perms::owner_read | fs::perms::owner_write);
}

void sign_document(const std::string& openssl, const fs::path& dir, const std::string& name) {
  run_openssl(openssl,
              {"smime", "-sign", "-text", "-in", (dir / (name + ".xml")).string(), "-out",
               (dir / (name + ".p7s")).string(), "-signer", (dir / "ca.pem").string(), "-inkey",
               (dir / "ca.key").string()},
              dir);
}

}  // namespace

std::string base_config_from_environment() {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  std::string s = uri ? uri : "";
  if (s.rfind("file://", 0) == 0) s = s.substr(7);
  if (s.find(',') != std::string::npos || s.find('<') != std::string::npos) return "";
  return s;
}

KeystoreResult create_keystore(const std::string& directory, const KeystoreOptions& o) {
  if (o.roles.empty()) throw std::invalid_argument("security init: no roles");
  if (o.validity_days < 1) throw std::invalid_argument("security init: validity must be at least one day");
  if (o.domains.min < 0 || o.domains.max > 232 || o.domains.min > o.domains.max)
    throw std::invalid_argument("security init: domain range must lie in [0, 232]");
  // Validate the base before anything is written, so a bad base leaves no half key store.
  const std::string base = read_text(o.base_config_path);
  try {
    cyclone_security_config(base, IdentityFiles{});
  } catch (const std::invalid_argument& e) {
    throw InputError(o.base_config_path, "Domain", e.what());
  }

  const fs::path dir = fs::absolute(directory).lexically_normal();
  if (fs::exists(dir / "ca.pem") && !o.overwrite)
    throw std::runtime_error("security init: " + dir.string() +
                             " already holds a key store (ca.pem); pass --force to replace it");
  fs::create_directories(dir);
  fs::permissions(dir, fs::perms::owner_all);

  const std::string& ssl = o.openssl;
  const std::string days = std::to_string(o.validity_days);
  make_key(ssl, dir / "ca.key", dir);
  run_openssl(ssl,
              {"req", "-x509", "-new", "-key", (dir / "ca.key").string(), "-sha256", "-days", days, "-subj",
               "/C=NL/O=Kestrel/CN=Kestrel deployment CA", "-out", (dir / "ca.pem").string()},
              dir);

  const std::time_t now = std::time(nullptr);
  // A day of slack before "now" so a peer whose clock is slightly behind still accepts.
  write_text(dir / "governance.xml", governance_xml(o.domains, o.protection));
  write_text(dir / "permissions.xml",
             permissions_xml(o.roles, o.domains, iso_utc(now - 86400), iso_utc(now + 86400L * o.validity_days)));
  sign_document(ssl, dir, "governance");
  sign_document(ssl, dir, "permissions");

  KeystoreResult result;
  result.directory = dir.string();
  for (const auto& role : o.roles) {
    const fs::path rd = dir / role.name;
    fs::create_directories(rd);
    make_key(ssl, rd / "key.pem", dir);
    run_openssl(ssl,
                {"req", "-new", "-key", (rd / "key.pem").string(), "-subj", openssl_subject(role), "-out",
                 (rd / "cert.csr").string()},
                dir);
    run_openssl(ssl,
                {"x509", "-req", "-in", (rd / "cert.csr").string(), "-CA", (dir / "ca.pem").string(), "-CAkey",
                 (dir / "ca.key").string(), "-CAcreateserial", "-sha256", "-days", days, "-out",
                 (rd / "cert.pem").string()},
                dir);
    fs::remove(rd / "cert.csr");
    IdentityFiles files;
    files.identity_ca = (dir / "ca.pem").string();
    files.permissions_ca = files.identity_ca;
    files.certificate = (rd / "cert.pem").string();
    files.private_key = (rd / "key.pem").string();
    files.governance = (dir / "governance.p7s").string();
    files.permissions = (dir / "permissions.p7s").string();
    const fs::path config = dir / (role.name + ".xml");
    write_text(config, cyclone_security_config(base, files));
    result.role_configs.push_back(config.string());
  }
  return result;
}

}  // namespace kestrel::security
