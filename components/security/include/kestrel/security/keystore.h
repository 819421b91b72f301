// `kestrel security init`: a self-contained key store for one deployment, made with the
// openssl command-line tool (Debian `openssl`). Layout under DIR:
//
//   ca.pem, ca.key                    ECDSA P-256 CA: identity CA and permissions CA
//   governance.xml, governance.p7s    domain rules (the .p7s is what DDS reads)
//   permissions.xml, permissions.p7s  one grant per role
//   <role>/cert.pem, <role>/key.pem   the role's identity (key mode 0600)
//   <role>.xml                        Cyclone DDS config for the role (CYCLONEDDS_URI or a
//                                     launch file's `dds_config:`)
#pragma once

#include <string>
#include <vector>

#include "kestrel/security/access_policy.h"

namespace kestrel::security {

struct KeystoreOptions {
  std::vector<Role> roles = default_roles();
  DomainRange domains;
  Protection protection = Protection::kEncrypt;
  int validity_days = 365;
  std::string base_config_path;  ///< Cyclone XML the role configs are derived from
  bool overwrite = false;        ///< replace an existing key store in DIR
  std::string openssl = "openssl";
};

struct KeystoreResult {
  std::string directory;                ///< absolute
  std::vector<std::string> role_configs; ///< absolute paths of <role>.xml, in role order
};

/// The Cyclone XML file named by $CYCLONEDDS_URI (a single `file://` URI or path), the natural base
/// for role configs: the secure config then keeps the network settings the user already runs
/// with. Empty when the variable is unset or holds inline XML or a list.
std::string base_config_from_environment();

/// Creates the key store. Throws kestrel::InputError naming the file for a bad base config,
/// and std::runtime_error with openssl's own message when a step fails. A DIR that already holds
/// a key store is refused unless `overwrite`.
KeystoreResult create_keystore(const std::string& directory, const KeystoreOptions& options);

}  // namespace kestrel::security
