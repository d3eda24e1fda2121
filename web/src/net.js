// The bridge connection: JSON text frames out, text or binary frames in (docs/xr-protocol.md).

/** The protocol this page speaks (hyperguider/xr/protocol.py PROTOCOL); `hello` must match. */
export const PROTOCOL = 1;

const DTYPES = {
  f4: Float32Array,
  u4: Uint32Array,
  i4: Int32Array,
  u1: Uint8Array,
  i1: Int8Array,
  u2: Uint16Array,
  i2: Int16Array,
};

/** Decode a binary frame: uint32 LE header length, JSON header, 4-byte aligned arrays. */
export function decodeFrame(buffer) {
  const n = new DataView(buffer).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, n)));
  const arrays = {};
  for (const m of header.arrays) {
    const Type = DTYPES[m.dtype];
    if (!Type) throw new Error(`unknown dtype ${m.dtype}`);
    const count = m.shape.reduce((a, b) => a * b, 1);
    arrays[m.name] = { data: new Type(buffer, m.offset, count), shape: m.shape };
  }
  delete header.arrays;
  header.arrays = arrays;
  return header;
}

/** A reconnecting websocket to the bridge; `onMessage(msg)` gets decoded messages. */
export class Bridge {
  constructor(url, onMessage, onStatus) {
    this.url = url;
    this.onMessage = onMessage;
    this.onStatus = onStatus;
    this.nextId = 1;
    this.ws = null;
    this.open = false;
    this.stopped = false;
    this.connect();
  }

  connect() {
    const ws = new WebSocket(this.url);
    ws.binaryType = 'arraybuffer';
    this.ws = ws;
    ws.onopen = () => {
      this.open = true;
      this.onStatus('connected');
    };
    ws.onclose = (ev) => {
      this.open = false;
      if (this.stopped) return;
      this.onStatus(`disconnected (${ev.code}${ev.reason ? ' ' + ev.reason : ''}), retrying…`);
      setTimeout(() => this.connect(), 1500);
    };
    ws.onmessage = (ev) => {
      const msg = typeof ev.data === 'string' ? JSON.parse(ev.data) : decodeFrame(ev.data);
      msg.receivedAt = performance.now();
      this.onMessage(msg);
    };
  }

  /** Close for good (no reconnect): the server speaks another protocol. */
  stop() {
    this.stopped = true;
    this.open = false;
    this.ws.close();
  }

  /** Send one client message; returns its id (echoed as `ref` in ack/error). */
  send(type, fields = {}) {
    const id = this.nextId++;
    if (this.open) this.ws.send(JSON.stringify({ type, id, ...fields }));
    return id;
  }
}
