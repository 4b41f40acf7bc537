// The official Foxglove WebSocket protocol client (@foxglove/ws-protocol's FoxgloveClient) against
// a server: node client.mjs URL SUBPROTOCOL TIMEOUT_S TOPIC...
// Subscribes to every advertised channel and, once each TOPIC has had a message (or at the
// timeout), prints one JSON line: the server's name, the advertised channels with their schema
// names, encodings and schema sizes, and per topic the message count, the first message's
// timestamp (ns) and its payload in base64.
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const [url, subprotocol, timeoutText, ...wanted] = process.argv.slice(2);
const ws = new WebSocket(url, [subprotocol]);
const client = new FoxgloveClient({ ws });
const report = { subprotocol: null, server: null, channels: {}, messages: {}, errors: [] };
const topicOf = new Map();

function finish(code) {
  report.subprotocol = ws.protocol;
  process.stdout.write(JSON.stringify(report) + "\n");
  client.close();
  process.exit(code);
}

setTimeout(() => finish(1), Number(timeoutText) * 1000);
client.on("error", (error) => report.errors.push(String(error?.message ?? error)));
client.on("close", () => finish(1));
client.on("serverInfo", (info) => { report.server = info.name; });
client.on("advertise", (channels) => {
  for (const channel of channels) {
    report.channels[channel.topic] = {
      schemaName: channel.schemaName, encoding: channel.encoding, schemaLength: channel.schema.length,
    };
    topicOf.set(client.subscribe(channel.id), channel.topic);
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const topic = topicOf.get(subscriptionId);
  const seen = report.messages[topic];
  if (seen) {
    seen.count += 1;
  } else {
    report.messages[topic] = {
      count: 1, timestamp: timestamp.toString(),
      data: Buffer.from(data.buffer, data.byteOffset, data.byteLength).toString("base64"),
    };
  }
  if (wanted.every((t) => report.messages[t])) finish(0);
});
