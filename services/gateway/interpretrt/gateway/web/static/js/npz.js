// Reading NumPy .npz archives in the browser: the demonstrations and test-drive trajectories the
// API returns as npz bytes. Numeric arrays only (little-endian float32/64, int32/64, bool);
// other entries (a JSON metadata string, say) come back as text when they are unicode scalars.

const LOCAL_HEADER = 0x04034b50;
const CENTRAL_HEADER = 0x02014b50;
const END_OF_CENTRAL = 0x06054b50;

function findEndOfCentral(view) {
  for (let at = view.byteLength - 22; at >= Math.max(0, view.byteLength - 65557); at--) {
    if (view.getUint32(at, true) === END_OF_CENTRAL) return at;
  }
  throw new Error("not a zip archive (no end-of-central-directory record)");
}

async function inflate(bytes) {
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate-raw"));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

// The entries of a zip archive as {name: Uint8Array}, read through the central directory
// (np.savez writes sizes there, not always in the local headers).
async function unzip(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const end = findEndOfCentral(view);
  const count = view.getUint16(end + 10, true);
  let at = view.getUint32(end + 16, true);
  const entries = {};
  const decoder = new TextDecoder();
  for (let i = 0; i < count; i++) {
    if (view.getUint32(at, true) !== CENTRAL_HEADER) throw new Error("damaged zip directory");
    const method = view.getUint16(at + 10, true);
    let compressed = view.getUint32(at + 20, true);
    const nameLength = view.getUint16(at + 28, true);
    const extraLength = view.getUint16(at + 30, true);
    const commentLength = view.getUint16(at + 32, true);
    let local = view.getUint32(at + 42, true);
    const name = decoder.decode(bytes.subarray(at + 46, at + 46 + nameLength));
    if (compressed === 0xffffffff || local === 0xffffffff) {
      // zip64 (numpy uses it for large members): sizes live in the extra field.
      const extra = at + 46 + nameLength;
      const uncompressedField = view.getUint32(at + 24, true) === 0xffffffff ? 8 : 0;
      compressed = Number(view.getBigUint64(extra + 4 + uncompressedField, true));
      if (local === 0xffffffff) local = Number(view.getBigUint64(extra + 4 + uncompressedField + 8, true));
    }
    if (view.getUint32(local, true) !== LOCAL_HEADER) throw new Error("damaged zip entry");
    const dataStart = local + 30 + view.getUint16(local + 26, true) + view.getUint16(local + 28, true);
    const raw = bytes.subarray(dataStart, dataStart + compressed);
    entries[name] = method === 0 ? raw : await inflate(raw);
    at += 46 + nameLength + extraLength + commentLength;
  }
  return entries;
}

const TYPED = { f4: Float32Array, f8: Float64Array, i4: Int32Array, i8: BigInt64Array, u1: Uint8Array, b1: Uint8Array };

// One .npy file: {shape, data} with data a typed array (copied, so it is aligned), or a string.
function parseNpy(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const major = bytes[6];
  const headerLength = major === 1 ? view.getUint16(8, true) : view.getUint32(8, true);
  const headerStart = major === 1 ? 10 : 12;
  const header = new TextDecoder().decode(bytes.subarray(headerStart, headerStart + headerLength));
  const descr = /'descr':\s*'([^']+)'/.exec(header)[1];
  const shapeText = /'shape':\s*\(([^)]*)\)/.exec(header)[1];
  const shape = shapeText.split(",").map((s) => s.trim()).filter(Boolean).map(Number);
  const body = bytes.slice(headerStart + headerLength);
  if (descr.startsWith("<U")) {
    const chars = new Uint32Array(body.buffer, 0, body.byteLength / 4);
    return { shape, data: String.fromCodePoint(...chars.filter((c) => c !== 0)) };
  }
  const kind = descr.replace(/^[<|=]/, "");
  const Type = TYPED[kind];
  if (!Type) throw new Error(`unsupported npy dtype ${descr}`);
  return { shape, data: new Type(body.buffer, 0, body.byteLength / Type.BYTES_PER_ELEMENT) };
}

// `readNpz(bytes)` → {name: {shape, data}} (names without the ".npy").
export async function readNpz(bytes) {
  const entries = await unzip(bytes);
  const arrays = {};
  for (const [name, data] of Object.entries(entries)) {
    arrays[name.replace(/\.npy$/, "")] = parseNpy(data);
  }
  return arrays;
}
