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
    </Internal>
  </Domain>
</CycloneDDS>
