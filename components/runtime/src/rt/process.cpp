#include "kestrel/rt/process.h"

#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <ctime>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"

namespace kestrel::rt {

namespace {
std::atomic<int> g_shutdown_code{-1};

sigset_t termination_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  return set;
}
}  // namespace

void block_termination_signals() {
  sigset_t set = termination_signals();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
}

void request_process_shutdown(int code) {
  int expected = -1;
  g_shutdown_code.compare_exchange_strong(expected, code);
}

ComponentHost::ComponentHost(Context& context, Clock::Kind clock_kind) : context_(context), clock_(clock_kind) {
  Node::set_shutdown_handler([](int code) { request_process_shutdown(code); });
}

ComponentHost::~ComponentHost() { shutdown_all(); }

void ComponentHost::add(const ComponentSpec& spec) {
  const ComponentInfo* info = ComponentRegistry::instance().find(spec.type);
  if (!info) {
    std::string known;
    for (const auto* c : ComponentRegistry::instance().all()) known += (known.empty() ? "" : ", ") + c->type;
    throw InputError(spec.where, "type", "unknown component type '" + spec.type + "' (known: " + known + ")");
  }
  for (const auto& existing : instances_)
    if (existing.node->name() == spec.name)
      throw InputError(spec.where, "name", "duplicate component name '" + spec.name + "'");
  Instance instance;
  instance.node = std::make_unique<Node>(context_, spec.name, spec.type, spec.parameters, spec.remaps, &clock_);
  instance.component = info->factory();
  instance.component->configure(*instance.node);
  instance.node->params().reject_unknown();
  instance.node->set_state(Node::State::kInactive);
  Node* node = instance.node.get();
  node->set_timer_gate(&all_active_);
  instance.stats_timer = context_.add_timer(kStatsPeriodS, &node->strand(), [node] { node->publish_stats(); });
  KLOG_INFO("launch", "configured " << spec.type << " '" << spec.name << "'");
  instances_.push_back(std::move(instance));
}

void ComponentHost::activate_all() {
  // Downstream first (launch files list sources first), and timers gated until the end, so a
  // source's first samples are never dropped by a consumer that is still inactive.
  for (auto it = instances_.rbegin(); it != instances_.rend(); ++it) {
    auto& i = *it;
    Node* node = i.node.get();
    Component* c = i.component.get();
    // Activate on the component's strand so activation never races its callbacks.
    node->strand().post([node, c] {
      c->activate();
      node->set_state(Node::State::kActive);
    });
    node->strand().drain();
  }
  all_active_.store(true);
}

int ComponentHost::spin() {
  sigset_t set = termination_signals();
  for (;;) {
    const int requested = g_shutdown_code.load();
    if (requested >= 0) return requested;
    timespec timeout{0, 100 * 1000 * 1000};
    siginfo_t info;
    const int sig = sigtimedwait(&set, &info, &timeout);
    if (sig > 0) {
      KLOG_INFO("launch", "received signal " << sig << ", shutting down");
      return 0;
    }
  }
}

void ComponentHost::shutdown_all() {
  if (shut_down_) return;
  shut_down_ = true;
  for (auto it = instances_.rbegin(); it != instances_.rend(); ++it) {
    Node* node = it->node.get();
    Component* c = it->component.get();
    node->strand().post([node, c] {
      node->set_state(Node::State::kInactive);
      c->deactivate();
      c->shutdown();
      node->set_state(Node::State::kFinalized);
    });
    node->strand().drain();
  }
  for (auto it = instances_.rbegin(); it != instances_.rend(); ++it) {
    context_.cancel_timer(it->stats_timer);
    it->node->strand().stop();
    it->component.reset();
    it->node.reset();
  }
  instances_.clear();
}

Node* ComponentHost::node(const std::string& name) {
  for (auto& i : instances_)
    if (i.node->name() == name) return i.node.get();
  return nullptr;
}

Component* ComponentHost::component(const std::string& name) {
  for (auto& i : instances_)
    if (i.node->name() == name) return i.component.get();
  return nullptr;
}

}  // namespace kestrel::rt
