#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <thread>

#include "kestrel/rt/cdr.h"
#include "kestrel/rt/node.h"
#include "rt_test_util.h"

namespace kestrel::rt {
namespace {

using Frame = kestrel_msg_dds__StereoFrame_;
using Ping = kestrel_msg_dds__Ping_;

using test::wait_until;

TEST(IntraProcess, EverySubscriberGetsTheSameObject) {
  Context context;
  Strand a("a"), b("b");
  std::atomic<const void*> seen_a{nullptr}, seen_b{nullptr};
  Subscription<Frame> sa(context, "rt/test/frames", Qos::sensor(), &a,
                         [&](const MessagePtr<Frame>& m) { seen_a = m.get(); });
  Subscription<Frame> sb(context, "rt/test/frames", Qos::sensor(), &b,
                         [&](const MessagePtr<Frame>& m) { seen_b = m.get(); });
  Publisher<Frame> pub(context, "rt/test/frames", Qos::sensor());
  auto msg = make_message<Frame>();
  resize_sequence(msg->left.data, 640 * 480);
  resize_sequence(msg->right.data, 640 * 480);
  pub.publish(msg);
  ASSERT_TRUE(wait_until([&] { return seen_a.load() && seen_b.load(); }));
  EXPECT_EQ(seen_a.load(), msg.get());
  EXPECT_EQ(seen_b.load(), msg.get());
  EXPECT_EQ(pub.local_subscribers(), 2u);
  EXPECT_EQ(pub.remote_subscribers(), 0u) << "local readers must not match over DDS";
}

TEST(IntraProcess, TransientLocalReplaysToLateSubscriber) {
  Context context;
  Strand s("s");
  Publisher<Ping> pub(context, "rt/test/latched", Qos::map());
  for (uint64_t i = 1; i <= 3; ++i) {
    auto m = make_message<Ping>();
    m->sequence_number = i;
    pub.publish(m);
  }
  std::atomic<uint64_t> got{0};
  Subscription<Ping> sub(context, "rt/test/latched", Qos::map(), &s,
                         [&](const MessagePtr<Ping>& m) { got = m->sequence_number; });
  ASSERT_TRUE(wait_until([&] { return got.load() != 0; }));
  EXPECT_EQ(got.load(), 3u) << "keep-last 1: only the newest sample is latched";
}

TEST(IntraProcess, KeepLastDropsOldestWhenConsumerIsSlow) {
  Context context;
  Strand s("slow");
  std::atomic<int> calls{0};
  std::mutex gate;
  gate.lock();
  Subscription<Ping> sub(context, "rt/test/slow", Qos::sensor(), &s, [&](const MessagePtr<Ping>&) {
    std::lock_guard<std::mutex> l(gate);
    ++calls;
  });
  Publisher<Ping> pub(context, "rt/test/slow", Qos::sensor());
  pub.publish(make_message<Ping>());
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // first callback now blocks on the gate
  for (int i = 0; i < 20; ++i) pub.publish(make_message<Ping>());
  gate.unlock();
  ASSERT_TRUE(wait_until([&] { return calls.load() == 1 + Qos::sensor().depth; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(calls.load(), 1 + Qos::sensor().depth);
  EXPECT_EQ(sub.dropped(), 20u - Qos::sensor().depth);
}

TEST(IntraProcess, LocalTypeMismatchIsAnError) {
  Context context;
  Strand s("s");
  Publisher<Ping> pub(context, "rt/test/typed", Qos::state());
  EXPECT_THROW(Publisher<Frame>(context, "rt/test/typed", Qos::state()), std::runtime_error);
}

TEST(Strand, RunsTasksInOrderAndDrains) {
  Strand s("order");
  std::vector<int> order;
  for (int i = 0; i < 100; ++i) s.post([&order, i] { order.push_back(i); });
  s.drain();
  ASSERT_EQ(order.size(), 100u);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(order[i], i);
}

TEST(Cdr, RoundTripAndRejectsTruncation) {
  auto m = make_message<nav_msgs_msg_dds__Odometry_>();
  set_string(m->header.frame_id, "odom");
  set_string(m->child_frame_id, "base_link");
  m->pose.pose.position.x = 1.25;
  m->pose.pose.orientation.w = 1;
  m->pose.covariance[35] = 0.5;
  const auto bytes = serialize_cdr(TopicType<nav_msgs_msg_dds__Odometry_>::descriptor(), m.get());
  EXPECT_EQ(bytes[0], 0);
  EXPECT_EQ(bytes[1], 1);
  const auto back = decode<nav_msgs_msg_dds__Odometry_>(bytes.data(), bytes.size());
  EXPECT_STREQ(back->child_frame_id, "base_link");
  EXPECT_DOUBLE_EQ(back->pose.pose.position.x, 1.25);
  EXPECT_DOUBLE_EQ(back->pose.covariance[35], 0.5);
  for (size_t cut : {size_t{3}, size_t{10}, bytes.size() / 2, bytes.size() - 1})
    EXPECT_THROW(decode<nav_msgs_msg_dds__Odometry_>(bytes.data(), cut), std::runtime_error) << cut;
}

TEST(Names, RosToDds) {
  EXPECT_EQ(dds_topic_name("/camera/left/image_raw"), "rt/camera/left/image_raw");
  EXPECT_EQ(dds_topic_name("goal_pose"), "rt/goal_pose");
  EXPECT_EQ(dds_topic_name("rt/x"), "rt/x");
}

}  // namespace
}  // namespace kestrel::rt
