// Decode every message of one .mcap file with Foxglove's own libraries and print JSON on stdout.
//
// Usage: node decode_bag.mjs FILE.mcap [FILE.mcap ...]   (one JSON document per line, one per file, in order)
//
// The decoding path is the one Foxglove uses for ROS 2 bags: @mcap/core reads the file (the stream reader
// for every record in file order, CRCs checked; the indexed reader -- what the Foxglove app uses on a
// seekable file -- for the summary's per-topic counts), @mcap/support's decompress handlers (wasm zstd /
// lz4 / bz2) inflate the chunks, @foxglove/rosmsg parses the schema text stored in the file (`ros2msg`,
// the concatenated definition) and @foxglove/rosmsg2-serialization's MessageReader decodes the CDR.
// Nothing from rig_sim is used. Output:
//   {profile, library, metadata: {name: {k: v}}, topics: {topic: {type, schema_encoding, message_encoding,
//    channel_metadata, count, indexed_count, decoded}}, messages: [{topic, log_time, publish_time,
//    sequence, msg}]}
// Times are nanosecond integers as decimal strings; 64-bit integer fields are {"$int": "<decimal>"};
// typed arrays are plain JSON arrays (every float64 printed with JavaScript's round-trip exact number
// formatting, so values compare exactly). A schema this path cannot decode (encoding `unknown`, a
// parse error) is reported in `decoded: false` plus `error`, and its messages carry `msg: null`.
import { open } from "node:fs/promises";
import { readFileSync } from "node:fs";

import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

function plain(value) {
  if (typeof value === "bigint") return { $int: value.toString() };
  if (ArrayBuffer.isView(value)) {
    return Array.from(value, (v) => (typeof v === "bigint" ? { $int: v.toString() } : v));
  }
  if (Array.isArray(value)) return value.map(plain);
  if (value !== null && typeof value === "object") {
    const out = {};
    for (const [k, v] of Object.entries(value)) out[k] = plain(v);
    return out;
  }
  if (typeof value === "number" && !Number.isFinite(value)) return { $float: String(value) };
  return value;
}

function makeDecoder(schema, messageEncoding) {
  if (messageEncoding !== "cdr") throw new Error(`message encoding ${messageEncoding} is not cdr`);
  if (schema === undefined) throw new Error("no schema");
  if (schema.encoding !== "ros2msg") throw new Error(`schema encoding '${schema.encoding}'`);
  const text = new TextDecoder().decode(schema.data);
  const definitions = parse(text, { ros2: true });
  if (definitions.length === 0) {
    // a 0-byte schema (rosbag2 writes std_msgs/msg/Empty so): a message without fields
    return () => ({});
  }
  const reader = new MessageReader(definitions);
  return (data) => {
    const msg = reader.readMessage(data);
    if (reader.lastReadHadTrailingBytes()) throw new Error("trailing bytes after the message");
    return msg;
  };
}

async function main() {
  const paths = process.argv.slice(2);
  if (paths.length === 0) throw new Error("usage: node decode_bag.mjs FILE.mcap [FILE.mcap ...]");
  const decompressHandlers = await loadDecompressHandlers();
  for (const path of paths) {
    process.stdout.write(JSON.stringify(await decode(path, decompressHandlers)) + "\n");
  }
}

async function decode(path, decompressHandlers) {
  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(readFileSync(path));
  const schemas = new Map();
  const channels = new Map();
  const decoders = new Map();
  const topics = {};
  const messages = [];
  const metadata = {};
  let profile;
  for (let rec; (rec = stream.nextRecord()); ) {
    switch (rec.type) {
      case "Header":
        profile = rec.profile;
        break;
      case "Schema":
        schemas.set(rec.id, rec);
        break;
      case "Channel": {
        channels.set(rec.id, rec);
        const schema = schemas.get(rec.schemaId);
        const info = (topics[rec.topic] ??= {
          type: schema?.name,
          schema_encoding: schema?.encoding,
          message_encoding: rec.messageEncoding,
          channel_metadata: Object.fromEntries(rec.metadata),
          count: 0,
          decoded: true,
        });
        if (!decoders.has(rec.id)) {
          try {
            decoders.set(rec.id, makeDecoder(schema, rec.messageEncoding));
          } catch (err) {
            decoders.set(rec.id, null);
            info.decoded = false;
            info.error = String(err.message ?? err);
          }
        }
        break;
      }
      case "Message": {
        const channel = channels.get(rec.channelId);
        if (channel === undefined) throw new Error(`message on unknown channel ${rec.channelId}`);
        const decode = decoders.get(rec.channelId);
        topics[channel.topic].count += 1;
        messages.push({
          topic: channel.topic,
          log_time: rec.logTime.toString(),
          publish_time: rec.publishTime.toString(),
          sequence: rec.sequence,
          msg: decode ? plain(decode(rec.data)) : null,
        });
        break;
      }
      case "Metadata":
        metadata[rec.name] = Object.fromEntries(rec.metadata);
        break;
      default:
        break;
    }
  }
  if (!stream.done()) throw new Error("file ends before its footer (stream reader not done)");

  // The Foxglove app's path for a seekable file: the summary, then the indexed messages.
  const handle = await open(path, "r");
  try {
    const readable = {
      size: async () => BigInt((await handle.stat()).size),
      read: async (offset, size) => {
        const buf = new Uint8Array(Number(size));
        await handle.read(buf, 0, Number(size), Number(offset));
        return buf;
      },
    };
    const indexed = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    for (const info of Object.values(topics)) info.indexed_count = 0;
    for await (const rec of indexed.readMessages()) {
      topics[indexed.channelsById.get(rec.channelId).topic].indexed_count += 1;
    }
  } finally {
    await handle.close();
  }
  return { profile, library: "@mcap/core", metadata, topics, messages };
}

main().catch((err) => {
  process.stderr.write(`decode_bag.mjs: ${err.stack ?? err}\n`);
  process.exit(1);
});
