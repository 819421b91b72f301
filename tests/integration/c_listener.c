/* Plain C subscriber built only from idl/ (generated code) and Cyclone DDS: receives
 * kestrel Ping messages on rt/demo/relayed and prints their sequence numbers.
 * usage: kestrel_c_listener DOMAIN COUNT [TIMEOUT_S] */
#include <stdio.h>
#include <stdlib.h>

#include "dds/dds.h"
#include "kestrel/msg/Ping.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: %s DOMAIN COUNT [TIMEOUT_S]\n", argv[0]);
    return 2;
  }
  const dds_domainid_t domain = (dds_domainid_t)atoi(argv[1]);
  const int wanted = atoi(argv[2]);
  const int timeout_s = argc > 3 ? atoi(argv[3]) : 20;
  dds_entity_t participant = dds_create_participant(domain, NULL, NULL);
  if (participant < 0) {
    fprintf(stderr, "participant: %s\n", dds_strretcode(-participant));
    return 1;
  }
  dds_entity_t topic = dds_create_topic(participant, &kestrel_msg_dds__Ping__desc, "rt/demo/relayed", NULL, NULL);
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_entity_t reader = dds_create_reader(participant, topic, qos, NULL);
  dds_delete_qos(qos);
  dds_entity_t waitset = dds_create_waitset(participant);
  dds_entity_t cond = dds_create_readcondition(reader, DDS_ANY_STATE);
  dds_waitset_attach(waitset, cond, reader);
  int received = 0;
  dds_time_t deadline = dds_time() + DDS_SECS(timeout_s);
  while (received < wanted && dds_time() < deadline) {
    dds_waitset_wait(waitset, NULL, 0, DDS_MSECS(200));
    void* samples[8] = {NULL};
    dds_sample_info_t infos[8];
    int n = dds_take(reader, samples, infos, 8, 8);
    for (int i = 0; i < n; i++) {
      if (!infos[i].valid_data) continue;
      const kestrel_msg_dds__Ping_* ping = (const kestrel_msg_dds__Ping_*)samples[i];
      printf("%llu\n", (unsigned long long)ping->sequence_number);
      received++;
    }
    if (n > 0) dds_return_loan(reader, samples, n);
  }
  dds_delete(participant);
  fflush(stdout);
  return received >= wanted ? 0 : 1;
}
