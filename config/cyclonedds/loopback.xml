<?xml version="1.0" encoding="UTF-8"?>
<!-- Loopback only: tests and single-machine runs. Nothing leaves the host.
     Multicast is disabled on lo, so discovery runs over unicast to localhost. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>
      <Peers><Peer address="localhost"/></Peers>
    </Discovery>
    <Internal>
      <!-- Best-effort stereo frames (600 KB) need a large receive buffer; needs
           net.core.rmem_max >= 4194304 (docs/config.md). -->
      <SocketReceiveBufferSize min="default" max="8MB"/>
      <!-- Largest legitimate Kestrel sample: the final /map/snapshot (and /octomap_full) of
           loop_course, 17.0 MB (3.39 M nodes x 5 B); a 640x480 mono8 StereoFrame is 0.6 MB.
           A larger sample from any peer is dropped by this participant before reassembly
           (one "dropping oversize" warning per writer and sample, on stderr); a local writer
           refuses it (dds_write fails, Kestrel logs it). docs/reliability.md. -->
      <MaxSampleSize>32MiB</MaxSampleSize>
    </Internal>
  </Domain>
</CycloneDDS>
