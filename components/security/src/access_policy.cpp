#include "kestrel/security/access_policy.h"

#include <set>
#include <sstream>
#include <stdexcept>

namespace kestrel::security {
namespace {

constexpr const char* kOrganisation = "Kestrel";
constexpr const char* kCountry = "NL";

// Topics an operator may command. Goals are the only command the stack takes from the ground.
const std::vector<std::string> kCommandTopics = {"rt/goal_pose"};

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

void append_domains(std::ostringstream& x, const DomainRange& d, const std::string& indent) {
  x << indent << "<domains><id_range><min>" << d.min << "</min><max>" << d.max << "</max></id_range></domains>\n";
}

void append_topics(std::ostringstream& x, const char* element, const std::vector<std::string>& topics) {
  if (topics.empty()) return;
  x << "        <" << element << "><topics>";
  for (const auto& t : topics) x << "<topic>" << xml_escape(t) << "</topic>";
  x << "</topics></" << element << ">\n";
}

}  // namespace

std::vector<Role> default_roles() {
  return {
      {"onboard", {"*"}, {"*"}},
      {"ground-viewer", {}, {"*"}},
      {"ground-operator", kCommandTopics, {"*"}},
  };
}

std::string subject_name(const Role& role) {
  return std::string("C=") + kCountry + ",O=" + kOrganisation + ",CN=" + role.name;
}

std::string openssl_subject(const Role& role) {
  return std::string("/C=") + kCountry + "/O=" + kOrganisation + "/CN=" + role.name;
}

std::vector<Role> select_roles(const std::string& comma_separated) {
  const auto known = default_roles();
  std::vector<Role> out;
  std::set<std::string> seen;
  std::stringstream in(comma_separated);
  std::string name;
  while (std::getline(in, name, ',')) {
    bool found = false;
    for (const auto& r : known) {
      if (r.name != name) continue;
      if (!seen.insert(name).second) throw std::invalid_argument("role '" + name + "' is listed twice");
      out.push_back(r);
      found = true;
    }
    if (!found) {
      std::string names;
      for (const auto& r : known) names += (names.empty() ? "" : ", ") + r.name;
      throw std::invalid_argument("unknown role '" + name + "' (known: " + names + ")");
    }
  }
  if (out.empty()) throw std::invalid_argument("no roles given");
  return out;
}

Protection parse_protection(const std::string& name) {
  if (name == "encrypt") return Protection::kEncrypt;
  if (name == "sign") return Protection::kSign;
  if (name == "none") return Protection::kNone;
  throw std::invalid_argument("unknown protection '" + name + "' (encrypt, sign or none)");
}

const char* protection_name(Protection p) {
  switch (p) {
    case Protection::kEncrypt: return "encrypt";
    case Protection::kSign: return "sign";
    case Protection::kNone: return "none";
  }
  return "?";
}

std::string governance_xml(const DomainRange& domains, Protection protection) {
  const char* kind = protection == Protection::kEncrypt ? "ENCRYPT" : protection == Protection::kSign ? "SIGN" : "NONE";
  // Discovery and liveliness stay protected even with payload protection NONE, so "none"
  // isolates the per-sample crypto cost in a benchmark.
  const char* discovery = protection == Protection::kNone ? "SIGN" : kind;
  std::ostringstream x;
  x << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
       "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\"\n"
       "     xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd\">\n"
       "  <domain_access_rules>\n"
       "    <domain_rule>\n";
  append_domains(x, domains, "      ");
  x << "      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>\n"
       "      <enable_join_access_control>true</enable_join_access_control>\n"
       "      <discovery_protection_kind>" << discovery << "</discovery_protection_kind>\n"
       "      <liveliness_protection_kind>" << discovery << "</liveliness_protection_kind>\n"
       "      <rtps_protection_kind>NONE</rtps_protection_kind>\n"
       "      <topic_access_rules>\n"
       "        <topic_rule>\n"
       "          <topic_expression>*</topic_expression>\n"
       "          <enable_discovery_protection>true</enable_discovery_protection>\n"
       "          <enable_liveliness_protection>true</enable_liveliness_protection>\n"
       "          <enable_read_access_control>true</enable_read_access_control>\n"
       "          <enable_write_access_control>true</enable_write_access_control>\n"
       "          <metadata_protection_kind>" << kind << "</metadata_protection_kind>\n"
       "          <data_protection_kind>" << kind << "</data_protection_kind>\n"
       "        </topic_rule>\n"
       "      </topic_access_rules>\n"
       "    </domain_rule>\n"
       "  </domain_access_rules>\n"
       "</dds>\n";
  return x.str();
}

std::string permissions_xml(const std::vector<Role>& roles, const DomainRange& domains,
                            const std::string& not_before, const std::string& not_after) {
  std::ostringstream x;
  x << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
       "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\"\n"
       "     xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd\">\n"
       "  <permissions>\n";
  for (const auto& role : roles) {
    x << "    <grant name=\"" << xml_escape(role.name) << "\">\n"
      << "      <subject_name>" << xml_escape(subject_name(role)) << "</subject_name>\n"
      << "      <validity><not_before>" << not_before << "</not_before><not_after>" << not_after
      << "</not_after></validity>\n";
    if (!role.publish_topics.empty() || !role.subscribe_topics.empty()) {
      x << "      <allow_rule>\n";
      append_domains(x, domains, "        ");
      append_topics(x, "publish", role.publish_topics);
      append_topics(x, "subscribe", role.subscribe_topics);
      x << "      </allow_rule>\n";
    }
    x << "      <default>DENY</default>\n"
      << "    </grant>\n";
  }
  x << "  </permissions>\n</dds>\n";
  return x.str();
}

std::string cyclone_security_config(const std::string& base, const IdentityFiles& f) {
  if (base.find("<Security") != std::string::npos)
    throw std::invalid_argument("the base config already has a <Security> element");
  const size_t open = base.find("<Domain");
  const size_t close = base.find("</Domain>");
  if (open == std::string::npos || close == std::string::npos || close < open)
    throw std::invalid_argument("the base config has no <Domain>...</Domain> element");
  auto uri = [](const std::string& path) { return "file:" + xml_escape(path); };
  std::ostringstream s;
  s << "    <!-- DDS-Security, written by `kestrel security init` -->\n"
       "    <Security>\n"
       "      <Authentication>\n"
       "        <Library path=\"dds_security_auth\" initFunction=\"init_authentication\" "
       "finalizeFunction=\"finalize_authentication\"/>\n"
       "        <IdentityCA>" << uri(f.identity_ca) << "</IdentityCA>\n"
       "        <IdentityCertificate>" << uri(f.certificate) << "</IdentityCertificate>\n"
       "        <PrivateKey>" << uri(f.private_key) << "</PrivateKey>\n"
       "      </Authentication>\n"
       "      <AccessControl>\n"
       "        <Library path=\"dds_security_ac\" initFunction=\"init_access_control\" "
       "finalizeFunction=\"finalize_access_control\"/>\n"
       "        <PermissionsCA>" << uri(f.permissions_ca) << "</PermissionsCA>\n"
       "        <Governance>" << uri(f.governance) << "</Governance>\n"
       "        <Permissions>" << uri(f.permissions) << "</Permissions>\n"
       "      </AccessControl>\n"
       "      <Cryptographic>\n"
       "        <Library path=\"dds_security_crypto\" initFunction=\"init_crypto\" finalizeFunction=\"finalize_crypto\"/>\n"
       "      </Cryptographic>\n"
       "    </Security>\n  ";
  std::string out = base;
  out.insert(close, s.str());
  return out;
}

}  // namespace kestrel::security
