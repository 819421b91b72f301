<?xml version="1.0" encoding="UTF-8"?>
<!-- Flight / ground-station link: an explicit interface (edit the name), multicast
     discovery, and a receive buffer large enough for best-effort stereo frames.
     Requires: sysctl -w net.core.rmem_max=8388608 (docs/config.md). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="wlan0" priority="default" multicast="default"/></Interfaces>
    </General>
    <Internal>
      <SocketReceiveBufferSize min="4MB" max="8MB"/>
      <!-- Refuse samples above 32 MiB from any peer (a rogue or broken publisher) before they
           are reassembled; Kestrel's largest legitimate sample is the map snapshot of
           loop_course, 17.0 MB (loopback.xml, docs/reliability.md). -->
      <MaxSampleSize>32MiB</MaxSampleSize>
    </Internal>
  </Domain>
</CycloneDDS>
