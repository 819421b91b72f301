// Component base class and registry (the rclcpp_components pattern without dlopen).
//
//   class StereoDepthComponent : public kestrel::rt::Component {
//     void configure(kestrel::rt::Node& node) override { ...params, pubs, subs... }
//   };
//   KESTREL_REGISTER_COMPONENT(StereoDepthComponent, "stereo_depth", "disparity + point cloud");
//
// Lifecycle: configure -> activate -> deactivate -> shutdown. configure() must not block (use
// timers); it throws kestrel::InputError for bad parameters. Subscriptions deliver only while
// active. shutdown() flushes outputs (files, last messages). Registration code must live in a
// kestrel_plugin() OBJECT library so the linker keeps it.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/rt/node.h"

namespace kestrel::rt {

class Component {
 public:
  virtual ~Component() = default;
  virtual void configure(Node& node) = 0;
  virtual void activate() {}
  virtual void deactivate() {}
  virtual void shutdown() {}
};

struct ComponentInfo {
  std::string type;
  std::string summary;
  std::function<std::unique_ptr<Component>()> factory;
};

class ComponentRegistry {
 public:
  static ComponentRegistry& instance();
  void add(ComponentInfo info);
  const ComponentInfo* find(const std::string& type) const;
  std::vector<const ComponentInfo*> all() const;

 private:
  std::map<std::string, ComponentInfo> components_;
};

struct ComponentRegistrar {
  ComponentRegistrar(const char* type, const char* summary, std::function<std::unique_ptr<Component>()> factory);
};

}  // namespace kestrel::rt

#define KESTREL_RT_CONCAT_INNER(a, b) a##b
#define KESTREL_RT_CONCAT(a, b) KESTREL_RT_CONCAT_INNER(a, b)
#define KESTREL_REGISTER_COMPONENT(Class, type_name, summary)                                   \
  static ::kestrel::rt::ComponentRegistrar KESTREL_RT_CONCAT(kestrel_component_, __LINE__)(    \
      type_name, summary, [] { return std::unique_ptr<::kestrel::rt::Component>(new Class()); })
