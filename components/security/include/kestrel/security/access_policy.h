// DDS-Security documents for a Kestrel deployment: who may join the domain, and which
// identity (role) may publish or subscribe which DDS topic.
//
// The texts follow the OMG DDS-Security 1.1 governance and permissions schemas, which
// Cyclone DDS's access-control plugin reads after they are S/MIME-signed by the permissions CA.
// Topic names here are DDS names (`rt/goal_pose`, `kestrel/stats`), with the DDS-Security
// fnmatch-style wildcards (`*`, `?`).
#pragma once

#include <string>
#include <vector>

namespace kestrel::security {

/// One identity of the deployment: an X.509 subject plus its publish/subscribe rights.
struct Role {
  std::string name;                           ///< file-system and grant name: `onboard`, `ground-viewer`
  std::vector<std::string> publish_topics;    ///< DDS topic patterns this role may write
  std::vector<std::string> subscribe_topics;  ///< DDS topic patterns this role may read
};

/// How much of the traffic is protected (the governance document's protection kinds).
enum class Protection {
  kEncrypt,  ///< discovery, liveliness, metadata and payload AES-GCM encrypted (default)
  kSign,     ///< authenticated (GMAC) but readable on the wire
  kNone,     ///< access control only: payload in clear (for measuring the cost of crypto)
};

struct DomainRange {
  int min = 0;
  int max = 230;
};

/// The three roles of a Kestrel flight:
/// - `onboard`: every component on the vehicle: reads and writes everything;
/// - `ground-viewer`: reads everything, writes nothing (a `Goal` from it is refused);
/// - `ground-operator`: reads everything, writes only goals (`rt/goal_pose`).
std::vector<Role> default_roles();

/// X.509 subject of a role's certificate in the RFC 4514-like form the permissions document
/// uses (`C=NL,O=Kestrel,CN=onboard`) and in the `/C=.../O=.../CN=...` form openssl takes.
std::string subject_name(const Role& role);
std::string openssl_subject(const Role& role);

/// Parses "onboard,ground-viewer" (names of default_roles()) — throws std::invalid_argument on
/// an unknown or duplicate name, or on an empty list.
std::vector<Role> select_roles(const std::string& comma_separated);
Protection parse_protection(const std::string& name);  ///< encrypt | sign | none
const char* protection_name(Protection p);

/// Unsigned governance document: join access control on (unauthenticated participants are not
/// allowed), read and write access control on every topic.
std::string governance_xml(const DomainRange& domains, Protection protection);

/// Unsigned permissions document with one grant per role, valid from `not_before` to
/// `not_after` (ISO 8601 UTC, `2026-12-13T00:00:00`), default DENY.
std::string permissions_xml(const std::vector<Role>& roles, const DomainRange& domains,
                            const std::string& not_before, const std::string& not_after);

/// Files of one role, absolute paths.
struct IdentityFiles {
  std::string identity_ca;   ///< CA certificate (PEM) that signed the identity certificate
  std::string certificate;   ///< the role's certificate (PEM)
  std::string private_key;   ///< the role's private key (PEM)
  std::string permissions_ca;
  std::string governance;    ///< signed governance (.p7s)
  std::string permissions;   ///< signed permissions (.p7s)
};

/// A complete Cyclone DDS configuration for one role: the `<Domain>` of `base_config_xml` (a
/// Cyclone XML document such as config/cyclonedds/loopback.xml) with a `<Security>` element
/// added. Throws std::invalid_argument when the base has no `<Domain ...>` element or already
/// has a `<Security>` one.
std::string cyclone_security_config(const std::string& base_config_xml, const IdentityFiles& files);

}  // namespace kestrel::security
