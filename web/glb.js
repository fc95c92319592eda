// Reads the binary glTF that GET /api/scene.glb answers: one node per light-mapped mesh, one
// triangle-list primitive each, tightly packed float attributes and u32 (or u16) indices.
// This is not a general glTF loader; it reads what relight writes and says so when it can't.

const GLB_MAGIC = 0x46546c67; // "glTF"
const CHUNK_JSON = 0x4e4f534a;
const CHUNK_BIN = 0x004e4942;

const COMPONENTS = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 };
const ARRAYS = { 5126: Float32Array, 5125: Uint32Array, 5123: Uint16Array };

/** Splits a GLB into its JSON and its binary chunk. */
function chunks(buffer) {
  const view = new DataView(buffer);
  if (buffer.byteLength < 20 || view.getUint32(0, true) !== GLB_MAGIC) {
    throw new Error('not a binary glTF file');
  }
  let json = null;
  let bin = null;
  for (let at = 12; at + 8 <= buffer.byteLength;) {
    const length = view.getUint32(at, true);
    const type = view.getUint32(at + 4, true);
    const start = at + 8;
    if (type === CHUNK_JSON) json = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, start, length)));
    if (type === CHUNK_BIN) bin = buffer.slice(start, start + length);
    at = start + length;
  }
  if (!json) throw new Error('the GLB has no JSON chunk');
  return { json, bin: bin ?? new ArrayBuffer(0) };
}

function accessorArray(json, bin, index) {
  const accessor = json.accessors[index];
  const view = json.bufferViews[accessor.bufferView];
  const Type = ARRAYS[accessor.componentType];
  const components = COMPONENTS[accessor.type];
  if (!Type || !components) throw new Error(`accessor ${index}: unsupported type`);
  if (view.byteStride && view.byteStride !== components * Type.BYTES_PER_ELEMENT) {
    throw new Error(`accessor ${index}: interleaved data is not supported`);
  }
  const offset = (view.byteOffset ?? 0) + (accessor.byteOffset ?? 0);
  return new Type(bin, offset, accessor.count * components);
}

/**
 * Parses a GLB into meshes: `{name, extras, positions, normals, uv1, indices, baseColor,
 * emission, doubleSided}` with world-space positions (relight writes identity transforms),
 * plus the bounds of all positions.
 */
export function parseGlb(buffer) {
  const { json, bin } = chunks(buffer);
  const meshes = [];
  const min = [Infinity, Infinity, Infinity];
  const max = [-Infinity, -Infinity, -Infinity];
  for (const node of json.nodes ?? []) {
    if (node.mesh === undefined) continue;
    for (const primitive of json.meshes[node.mesh].primitives) {
      const attributes = primitive.attributes;
      const uvAccessor = attributes.TEXCOORD_1 ?? attributes.TEXCOORD_0;
      if (attributes.POSITION === undefined || uvAccessor === undefined) continue;
      const material = json.materials?.[primitive.material] ?? {};
      const pbr = material.pbrMetallicRoughness ?? {};
      const strength = material.extensions?.KHR_materials_emissive_strength?.emissiveStrength ?? 1;
      const positions = accessorArray(json, bin, attributes.POSITION);
      for (let i = 0; i < positions.length; i += 3) {
        for (let axis = 0; axis < 3; axis++) {
          min[axis] = Math.min(min[axis], positions[i + axis]);
          max[axis] = Math.max(max[axis], positions[i + axis]);
        }
      }
      meshes.push({
        name: node.name ?? `node ${meshes.length}`,
        extras: node.extras ?? {},
        positions,
        normals: attributes.NORMAL !== undefined ? accessorArray(json, bin, attributes.NORMAL) : null,
        uv1: accessorArray(json, bin, uvAccessor),
        indices: primitive.indices !== undefined ? accessorArray(json, bin, primitive.indices) : null,
        baseColor: (pbr.baseColorFactor ?? [1, 1, 1, 1]).slice(0, 3),
        emission: (material.emissiveFactor ?? [0, 0, 0]).map((c) => c * strength),
        doubleSided: material.doubleSided === true,
      });
    }
  }
  return { meshes, bounds: { min, max } };
}
