// Write batching (Qos::batched()): when held samples are flushed, and that none is lost;
// resource limits (Qos::limited()).
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "kestrel/rt/node.h"
#include "rt_test_util.h"

namespace kestrel::rt {
namespace {

using Ping = kestrel_msg_dds__Ping_;

using test::wait_until;

std::shared_ptr<Ping> ping(uint64_t seq) {
  auto m = make_message<Ping>();
  m->sequence_number = seq;
  return m;
}

// Transient-local writers always write to DDS (late joiners on other hosts), so DDS write
// batching is exercised without a second process.
Qos batched_log() { return Qos::log().batched(); }

TEST(Batching, DescribedAndOffByDefault) {
  EXPECT_FALSE(Qos::state().batch);
  EXPECT_TRUE(Qos::state().batched().batch);
  EXPECT_EQ(Qos::state().batched().reliable, Qos::state().reliable);
  EXPECT_NE(Qos::sensor().batched().describe().find("batched"), std::string::npos);
  EXPECT_EQ(Qos::sensor().describe().find("batched"), std::string::npos);
}

TEST(QosLimits, LimitedSetsTheDdsResourceLimit) {
  const Qos q = Qos::keep_all().limited(10000);
  EXPECT_NE(q.describe().find("max 10000 samples"), std::string::npos);
  for (bool reader : {true, false}) {
    dds_qos_t* dq = make_dds_qos(q, reader);
    int32_t max_samples = 0, max_instances = 0, max_per_instance = 0;
    ASSERT_TRUE(dds_qget_resource_limits(dq, &max_samples, &max_instances, &max_per_instance));
    EXPECT_EQ(max_samples, 10000);
    EXPECT_EQ(max_instances, DDS_LENGTH_UNLIMITED);
    dds_delete_qos(dq);
  }
  dds_qos_t* unlimited = make_dds_qos(Qos::keep_all(), true);
  int32_t max_samples = 0, max_instances = 0, max_per_instance = 0;
  if (dds_qget_resource_limits(unlimited, &max_samples, &max_instances, &max_per_instance)) {
    EXPECT_EQ(max_samples, DDS_LENGTH_UNLIMITED);
  }
  dds_delete_qos(unlimited);
}

TEST(Batching, AStrandFlushesOnceAfterABurstAndNothingIsLost) {
  Context context;
  Strand strand("burst", context.participant());
  Publisher<Ping> pub(context, "rt/test/batch_burst", batched_log());
  ASSERT_TRUE(pub.batched());

  // A plain reader that accepts same-process writers sees what the DDS writer wrote.
  dds_qos_t* rq = make_dds_qos(Qos::log(), true);
  dds_qset_ignorelocal(rq, DDS_IGNORELOCAL_NONE);
  const dds_entity_t reader = dds_create_reader(
      context.participant(), context.topic("rt/test/batch_burst", TopicType<Ping>::descriptor()), rq, nullptr);
  dds_delete_qos(rq);
  ASSERT_GT(reader, 0);

  constexpr uint64_t kBurst = 20;
  strand.post([&] {
    for (uint64_t i = 1; i <= kBurst; ++i) pub.publish(ping(i));
  });
  ASSERT_TRUE(wait_until([&] { return pub.flushes() >= 1; })) << "the strand never flushed the batched writer";
  strand.drain();
  strand.post([] {});  // one more idle round: a second flush would be a bug (nothing new was written)
  strand.drain();
  EXPECT_EQ(pub.flushes(), 1u) << "a burst written by one callback must leave in one flush";

  std::vector<uint64_t> got;
  void* samples[32] = {nullptr};
  dds_sample_info_t infos[32];
  const int n = dds_take(reader, samples, infos, 32, 32);
  for (int i = 0; i < n; ++i)
    if (infos[i].valid_data) got.push_back(static_cast<const Ping*>(samples[i])->sequence_number);
  if (n > 0) dds_return_loan(reader, samples, n);
  dds_delete(reader);
  ASSERT_EQ(got.size(), kBurst);
  for (uint64_t i = 0; i < kBurst; ++i) EXPECT_EQ(got[i], i + 1);
}

TEST(Batching, OtherThreadsFlushExplicitly) {
  Context context;
  Publisher<Ping> pub(context, "rt/test/batch_explicit", batched_log());
  Publisher<Ping> plain(context, "rt/test/batch_plain", Qos::log());
  EXPECT_FALSE(batched_writes_pending());
  plain.publish(ping(1));
  EXPECT_FALSE(batched_writes_pending()) << "an unbatched writer has nothing to flush";
  for (uint64_t i = 1; i <= 5; ++i) pub.publish(ping(i));
  EXPECT_TRUE(batched_writes_pending());
  EXPECT_EQ(pub.flushes(), 0u);
  flush_batched_writes();
  EXPECT_FALSE(batched_writes_pending());
  EXPECT_EQ(pub.flushes(), 1u);
  pub.flush();  // nothing new since: no datagram to send
  EXPECT_EQ(pub.flushes(), 1u);
  EXPECT_EQ(plain.flushes(), 0u);
}

TEST(Batching, APublisherDestroyedOnAnotherThreadIsSkipped) {
  Context context;
  auto pub = std::make_unique<Publisher<Ping>>(context, "rt/test/batch_gone", batched_log());
  pub->publish(ping(1));
  EXPECT_TRUE(batched_writes_pending());
  std::thread([&] { pub.reset(); }).join();  // its destructor flushes what it held
  flush_batched_writes();                     // must not touch the dead publisher
  EXPECT_FALSE(batched_writes_pending());
}

}  // namespace
}  // namespace kestrel::rt
