// Reads an MCAP file with the reference JavaScript implementation (@mcap/core) and prints
// its channels and per-channel message counts as JSON. With a second argument (expected JSON
// written by mcap_write_sample) it compares and exits 1 on any difference.
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { crc32 } from "@foxglove/crc";
import { decompress } from "fzstd";
import { open, readFile } from "node:fs/promises";

const [file, expectedFile] = process.argv.slice(2);
const handle = await open(file, "r");
const size = BigInt((await handle.stat()).size);
const readable = {
  size: async () => size,
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await handle.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const decompressHandlers = { zstd: (data, decompressedSize) => decompress(data, new Uint8Array(Number(decompressedSize))) };

// 1. Indexed reader: summary (its CRC is checked by @mcap/core), chunk indexes, chunk CRCs.
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const counts = new Map();
let indexed = 0;
let lastTime = -1n;
let ordered = true;
for await (const m of reader.readMessages({ validateCrcs: true })) {
  counts.set(m.channelId, (counts.get(m.channelId) ?? 0) + 1);
  if (m.logTime < lastTime) ordered = false;
  lastTime = m.logTime;
  ++indexed;
}

// 2. Streaming reader over the whole file (every record parsed in order, chunk CRCs checked).
const bytes = await readFile(file);
const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
stream.append(bytes);
let streamed = 0;
let dataEnd;
for (let rec; (rec = stream.nextRecord()); ) {
  if (rec.type === "Message") ++streamed;
  if (rec.type === "DataEnd") dataEnd = rec;
}
if (!stream.done()) throw new Error("stream reader did not reach the end of the file");

// 3. Data section CRC: all bytes from the file start up to the DataEnd record.
let dataCrc = "absent";
if (dataEnd && dataEnd.dataSectionCrc !== 0) {
  const computed = crc32(bytes.subarray(0, Number(reader.dataEndOffset)));
  dataCrc = computed === dataEnd.dataSectionCrc ? "ok" : `mismatch (stored ${dataEnd.dataSectionCrc}, computed ${computed})`;
}

const result = {
  profile: reader.header.profile,
  library: reader.header.library,
  messages: indexed,
  streamed_messages: streamed,
  log_time_ordered: ordered,
  chunks: reader.chunkIndexes.length,
  data_crc: dataCrc,
  statistics_message_count: reader.statistics ? Number(reader.statistics.messageCount) : null,
  channels: [...reader.channelsById.values()].map((c) => ({
    id: c.id,
    topic: c.topic,
    message_encoding: c.messageEncoding,
    schema: reader.schemasById.get(c.schemaId)?.name ?? "",
    schema_encoding: reader.schemasById.get(c.schemaId)?.encoding ?? "",
    metadata: Object.fromEntries(c.metadata),
    messages: counts.get(c.id) ?? 0,
  })),
};
console.log(JSON.stringify(result, null, 2));

if (expectedFile) {
  const expected = JSON.parse(await readFile(expectedFile, "utf8"));
  const problems = [];
  if (result.profile !== expected.profile) problems.push(`profile ${result.profile} != ${expected.profile}`);
  if (result.messages !== expected.messages) problems.push(`indexed messages ${result.messages} != ${expected.messages}`);
  if (streamed !== expected.messages) problems.push(`streamed messages ${streamed} != ${expected.messages}`);
  if (!ordered) problems.push("indexed messages not in log-time order");
  if (result.chunks !== expected.chunks) problems.push(`chunks ${result.chunks} != ${expected.chunks}`);
  if (dataCrc !== "ok") problems.push(`data section CRC ${dataCrc}`);
  for (const ch of expected.channels) {
    const got = result.channels.find((c) => c.topic === ch.topic);
    if (!got) { problems.push(`channel ${ch.topic} missing`); continue; }
    for (const key of ["messages", "schema", "schema_encoding", "message_encoding"])
      if (got[key] !== ch[key]) problems.push(`${ch.topic}.${key}: ${got[key]} != ${ch[key]}`);
    for (const [k, v] of Object.entries(ch.metadata ?? {}))
      if (got.metadata[k] !== v) problems.push(`${ch.topic}.metadata.${k} differs`);
  }
  if (result.channels.length !== expected.channels.length) problems.push("channel count differs");
  for (const p of problems) console.error("FAIL " + p);
  process.exit(problems.length ? 1 : 0);
}
