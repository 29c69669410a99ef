// Reads an MCAP with @mcap/core and runs Lichtblick's own parseChannel on every channel, then
// deserializes every message with what it returns, as the app does before any panel (README.md).
import { readFileSync } from "node:fs";
import { McapStreamReader } from "@mcap/core";
import { decompress } from "fzstd";
import { parseChannel } from "./parseChannel";

const path = process.argv[2]!;
const reader = new McapStreamReader({ decompressHandlers: { zstd: (data) => decompress(data) } });
reader.append(readFileSync(path));
const schemas = new Map<number, { name: string; encoding: string; data: Uint8Array }>();
const parsed = new Map<number, ReturnType<typeof parseChannel> | Error>();
const topics = new Map<number, string>();
const counts: Record<string, number> = {};
const errors: string[] = [];
for (let record; (record = reader.nextRecord()); ) {
  if (record.type === "Schema") schemas.set(record.id, record);
  if (record.type === "Channel") {
    topics.set(record.id, record.topic);
    try {
      parsed.set(record.id, parseChannel({ messageEncoding: record.messageEncoding, schema: schemas.get(record.schemaId) }));
    } catch (err) {
      parsed.set(record.id, err as Error);
      errors.push(`Error in topic ${record.topic}: ${(err as Error).message}`);
    }
  }
  if (record.type === "Message") {
    const channel = parsed.get(record.channelId)!;
    const topic = topics.get(record.channelId)!;
    if (channel instanceof Error) continue;
    try {
      const value = channel.deserialize(record.data) as Record<string, unknown>;
      if (value == undefined || typeof value !== "object") throw new Error("not an object");
      counts[topic] = (counts[topic] ?? 0) + 1;
    } catch (err) {
      errors.push(`${topic}: message not decoded: ${(err as Error).message}`);
    }
  }
}
console.log(JSON.stringify({ file: path, channels: topics.size, counts, errors: errors.slice(0, 20), error_count: errors.length }, null, 1));
process.exit(errors.length ? 1 : 0);
