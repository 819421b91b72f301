#include "kestrel/rt/component.h"

#include <cstdio>
#include <cstdlib>

namespace kestrel::rt {

ComponentRegistry& ComponentRegistry::instance() {
  static ComponentRegistry registry;
  return registry;
}

void ComponentRegistry::add(ComponentInfo info) {
  if (components_.count(info.type)) {
    std::fprintf(stderr, "kestrel: component type '%s' registered twice\n", info.type.c_str());
    std::abort();
  }
  const std::string key = info.type;
  components_.emplace(key, std::move(info));
}

const ComponentInfo* ComponentRegistry::find(const std::string& type) const {
  auto it = components_.find(type);
  return it == components_.end() ? nullptr : &it->second;
}

std::vector<const ComponentInfo*> ComponentRegistry::all() const {
  std::vector<const ComponentInfo*> out;
  for (const auto& kv : components_) out.push_back(&kv.second);
  return out;
}

ComponentRegistrar::ComponentRegistrar(const char* type, const char* summary,
                                       std::function<std::unique_ptr<Component>()> factory) {
  ComponentRegistry::instance().add(ComponentInfo{type, summary, std::move(factory)});
}

}  // namespace kestrel::rt
