//! The JSON-aware mutations of the glTF fuzzer: numbers made huge, negative or fractional,
//! keys deleted, arrays duplicated, accessor types / component types / counts / offsets, view
//! strides, node children, URIs, textures, relight's marks and lights changed. One function
//! per family; `mutate_json` draws the family, then the family draws the rest, in the order
//! the one function of before drew them (a seed still makes the same input).

use serde_json::{json, Value};

use crate::support::fuzz::{pointers, Rng};

const INTERESTING_INTEGERS: [i128; 24] = [
    0,
    1,
    -1,
    2,
    3,
    4,
    7,
    12,
    100,
    255,
    256,
    5120,
    5126,
    65535,
    65536,
    (1 << 31) - 1,
    1 << 31,
    (1 << 32) - 1,
    1 << 32,
    1 << 53,
    u64::MAX as i128,
    i64::MIN as i128,
    -100,
    1 << 24,
];

fn interesting_number(rng: &mut Rng, old: Option<&Value>) -> Value {
    match rng.below(4) {
        0 | 1 => {
            let n = *rng.pick(&INTERESTING_INTEGERS);
            if n >= 0 {
                json!(n as u64)
            } else {
                json!(n as i64)
            }
        }
        2 => json!(*rng
            .pick(&[0.5, -0.0, 1e-45, 1e-300, 3.4e38, 1e39, 1e300, -1e300, -0.5, 1.5, 7.0, 1e10])),
        _ => {
            let old = old.and_then(Value::as_i64).unwrap_or(0);
            json!(old.saturating_add(rng.below(9) as i64 - 4))
        }
    }
}

/// A random element of the array at `key`, for in-place edits.
fn element<'a>(root: &'a mut Value, key: &str, rng: &mut Rng) -> Option<&'a mut Value> {
    let items = root.get_mut(key)?.as_array_mut()?;
    let i = rng.below(items.len());
    items.get_mut(i)
}

fn array_len(root: &Value, key: &str) -> usize {
    root.get(key).and_then(Value::as_array).map_or(0, Vec::len)
}

const URIS: [&str; 12] = [
    "/etc/passwd",
    "/dev/zero",
    "../../../../etc/passwd",
    "%2Fetc%2Fpasswd",
    "file:///etc/passwd",
    "nowhere.bin",
    "%",
    "%4",
    "data:application/octet-stream;base64,AAAA",
    "data:application/octet-stream;base64,!!!",
    "data:,plain",
    ".",
];

/// Sets `key` of `value` if it is an object (a mutation may have made it anything).
fn set(value: &mut Value, key: &str, new: Value) {
    if let Some(map) = value.as_object_mut() {
        map.insert(key.to_string(), new);
    }
}

/// One JSON mutation of `root`, of a family drawn from `rng`.
pub(super) fn mutate_json(root: &mut Value, rng: &mut Rng) {
    match rng.below(12) {
        0 | 1 => change_a_number(root, rng),
        2 => delete_a_key(root, rng),
        3 => change_an_array(root, rng),
        4 | 5 => change_an_accessor(root, rng),
        6 => change_a_buffer_view(root, rng),
        7 => change_a_node(root, rng),
        8 => change_a_primitive(root, rng),
        9 => change_a_buffer(root, rng),
        10 => add_a_texture(root, rng),
        _ => change_scenes_marks_or_lights(root, rng),
    }
}

/// An index below `len` (most often), or an interesting number.
fn index_or_wild(rng: &mut Rng, len: usize) -> Value {
    if rng.chance(80) {
        json!(rng.below(len.max(1)))
    } else {
        interesting_number(rng, None)
    }
}

/// A number anywhere made interesting (huge, negative, fractional, or one off).
fn change_a_number(root: &mut Value, rng: &mut Rng) {
    let mut all = Vec::new();
    pointers(root, String::new(), &mut all);
    let numbers: Vec<&String> = all
        .iter()
        .filter(|p| root.pointer(p).is_some_and(Value::is_number))
        .collect();
    if numbers.is_empty() {
        return;
    }
    let pointer = (*rng.pick(&numbers)).clone();
    let new = interesting_number(rng, root.pointer(&pointer));
    if let Some(slot) = root.pointer_mut(&pointer) {
        *slot = new;
    }
}

/// A key deleted anywhere.
fn delete_a_key(root: &mut Value, rng: &mut Rng) {
    let mut all = Vec::new();
    pointers(root, String::new(), &mut all);
    let objects: Vec<&String> = all
        .iter()
        .filter(|p| root.pointer(p).is_some_and(Value::is_object))
        .collect();
    if objects.is_empty() {
        return;
    }
    let pointer = (*rng.pick(&objects)).clone();
    if let Some(map) = root.pointer_mut(&pointer).and_then(Value::as_object_mut) {
        if !map.is_empty() {
            let key = map
                .keys()
                .nth(rng.below(map.len()))
                .cloned()
                .unwrap_or_default();
            map.remove(&key);
        }
    }
}

/// An array element duplicated or removed, or a subtree copied over another.
fn change_an_array(root: &mut Value, rng: &mut Rng) {
    let mut all = Vec::new();
    pointers(root, String::new(), &mut all);
    let arrays: Vec<&String> = all
        .iter()
        .filter(|p| root.pointer(p).is_some_and(Value::is_array))
        .collect();
    if arrays.is_empty() {
        return;
    }
    let pointer = (*rng.pick(&arrays)).clone();
    let donor = root.pointer(rng.pick(all.as_slice()).as_str()).cloned();
    let choice = rng.below(3);
    if let Some(items) = root.pointer_mut(&pointer).and_then(Value::as_array_mut) {
        if items.is_empty() {
            return;
        }
        let i = rng.below(items.len());
        match choice {
            0 => {
                let copy = items[i].clone();
                items.push(copy);
            }
            1 => {
                items.remove(i);
            }
            _ => {
                if let Some(donor) = donor {
                    items[i] = donor;
                }
            }
        }
    }
}

/// An accessor's component type, type, count, offset, normalization, view or sparse part.
fn change_an_accessor(root: &mut Value, rng: &mut Rng) {
    let views = array_len(root, "bufferViews");
    let Some(accessor) = element(root, "accessors", rng) else {
        return;
    };
    match rng.below(7) {
        0 => set(
            accessor,
            "componentType",
            json!(*rng.pick(&[5120, 5121, 5122, 5123, 5125, 5126, 5124, 1])),
        ),
        1 => set(
            accessor,
            "type",
            json!(*rng.pick(&["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4"])),
        ),
        2 => set(
            accessor,
            "count",
            interesting_number(rng, accessor.get("count")),
        ),
        3 => set(
            accessor,
            "byteOffset",
            interesting_number(rng, accessor.get("byteOffset")),
        ),
        4 => set(accessor, "normalized", json!(rng.chance(50))),
        5 => set(accessor, "bufferView", index_or_wild(rng, views)),
        _ => set(
            accessor,
            "sparse",
            json!({
                "count": interesting_number(rng, None),
                "indices": {
                    "bufferView": index_or_wild(rng, views),
                    "byteOffset": rng.below(16),
                    "componentType": *rng.pick(&[5121, 5123, 5125]),
                },
                "values": { "bufferView": index_or_wild(rng, views), "byteOffset": rng.below(16) }
            }),
        ),
    }
}

/// A buffer view's stride, offset, length or buffer.
fn change_a_buffer_view(root: &mut Value, rng: &mut Rng) {
    let buffers = array_len(root, "buffers");
    let Some(view) = element(root, "bufferViews", rng) else {
        return;
    };
    match rng.below(4) {
        0 => set(
            view,
            "byteStride",
            json!(*rng.pick(&[0, 1, 4, 6, 8, 12, 24, 252, 256])),
        ),
        1 => set(
            view,
            "byteOffset",
            interesting_number(rng, view.get("byteOffset")),
        ),
        2 => set(
            view,
            "byteLength",
            interesting_number(rng, view.get("byteLength")),
        ),
        _ => set(view, "buffer", index_or_wild(rng, buffers)),
    }
}

/// A node's children, mesh, light or transform.
fn change_a_node(root: &mut Value, rng: &mut Rng) {
    let nodes = array_len(root, "nodes");
    let meshes = array_len(root, "meshes");
    let me = rng.below(nodes);
    let Some(node) = root.get_mut("nodes").and_then(|n| n.get_mut(me)) else {
        return;
    };
    match rng.below(5) {
        0 => set(node, "children", json!([me])),
        1 => {
            let children: Vec<Value> = (0..1 + rng.below(3))
                .map(|_| index_or_wild(rng, nodes))
                .collect();
            set(node, "children", Value::Array(children));
        }
        2 => set(node, "mesh", index_or_wild(rng, meshes)),
        3 => set(
            node,
            "extensions",
            json!({"KHR_lights_punctual": {"light": rng.below(4)}}),
        ),
        _ => {
            let big = *rng.pick(&[1e38, -1e38, 0.0, 1e-30, 3.0e38]);
            set(node, "scale", json!([big, big, big]));
        }
    }
}

/// A primitive's indices, attributes or mode.
fn change_a_primitive(root: &mut Value, rng: &mut Rng) {
    let accessors = array_len(root, "accessors");
    let Some(mesh) = element(root, "meshes", rng) else {
        return;
    };
    let Some(primitive) = mesh
        .get_mut("primitives")
        .and_then(Value::as_array_mut)
        .and_then(|p| p.first_mut())
    else {
        return;
    };
    let attribute = *rng.pick(&["POSITION", "TEXCOORD_1", "NORMAL", "TEXCOORD_0"]);
    match rng.below(3) {
        0 => set(primitive, "indices", index_or_wild(rng, accessors)),
        1 => {
            let new = index_or_wild(rng, accessors);
            if let Some(attributes) = primitive.get_mut("attributes") {
                set(attributes, attribute, new);
            }
        }
        _ => set(primitive, "mode", json!(rng.below(8))),
    }
}

/// A buffer's URI or length.
fn change_a_buffer(root: &mut Value, rng: &mut Rng) {
    let Some(buffer) = element(root, "buffers", rng) else {
        return;
    };
    if rng.chance(60) {
        set(buffer, "uri", json!(*rng.pick(&URIS)));
    } else {
        set(
            buffer,
            "byteLength",
            interesting_number(rng, buffer.get("byteLength")),
        );
    }
}

/// A base colour texture from somewhere.
fn add_a_texture(root: &mut Value, rng: &mut Rng) {
    let source = if rng.chance(50) {
        json!({ "uri": *rng.pick(&URIS) })
    } else {
        json!({ "bufferView": rng.below(4), "mimeType": "image/png" })
    };
    set(root, "images", json!([source]));
    set(root, "textures", json!([{ "source": 0 }]));
    if let Some(material) = element(root, "materials", rng) {
        set(
            material,
            "pbrMetallicRoughness",
            json!({ "baseColorTexture": { "index": 0 } }),
        );
    }
}

/// Scenes, relight's marks, and lights.
fn change_scenes_marks_or_lights(root: &mut Value, rng: &mut Rng) {
    let nodes = array_len(root, "nodes");
    let choice = rng.below(4);
    if choice == 0 {
        let extras = match rng.below(3) {
            0 => json!({ "relight_toggleable": true }),
            1 => {
                json!({ "relight_static": true, "relight_angular_radius": interesting_number(rng, None) })
            }
            _ => json!({ "relight_toggleable": "yes", "relight_static": 1 }),
        };
        if let Some(node) = element(root, "nodes", rng) {
            set(node, "extras", extras);
        }
    } else if choice == 1 {
        let extras = json!({
            "relight_atlas_size": interesting_number(rng, None),
            "relight_tile_size": interesting_number(rng, None),
            "relight_uv_layout": *rng.pick(&["per_mesh", "shared", "mesh", "bogus"]),
        });
        if let Some(scene) = element(root, "scenes", rng) {
            set(scene, "extras", extras);
        }
    } else if choice == 2 {
        set(
            root,
            "scenes",
            json!([{ "nodes": [index_or_wild(rng, nodes), index_or_wild(rng, nodes)] }]),
        );
    } else if let Some(light) = root
        .pointer_mut("/extensions/KHR_lights_punctual/lights")
        .and_then(Value::as_array_mut)
        .and_then(|l| l.first_mut())
    {
        set(
            light,
            "type",
            json!(*rng.pick(&["point", "spot", "directional", "area"])),
        );
        set(
            light,
            "spot",
            json!({
                "innerConeAngle": interesting_number(rng, None),
                "outerConeAngle": interesting_number(rng, None)
            }),
        );
        set(light, "range", interesting_number(rng, None));
    }
}
