//! Node names made unique. glTF does not require unique names, but lights and toggleable
//! objects are addressed by them, so nodes that share a name with an earlier node (in index
//! order) are given a stable suffix the way Blender names copies: the first keeps `label`, the
//! next become `label.001`, `label.002`, … (skipping any suffix another node already has).
//! The same file always gives the same names; one note says which were renamed.

use std::collections::HashSet;

/// Per node (by index), its unique name; unnamed nodes are `node<index>`. And the note to
/// give when some were renamed.
pub(super) fn unique_node_names(gltf: &gltf::Gltf) -> (Vec<String>, Option<String>) {
    let given: Vec<String> = gltf.nodes().map(|node| super::node_name(&node)).collect();
    let mut taken: HashSet<String> = HashSet::with_capacity(given.len());
    // Names as given are claimed first by the nodes that hold them first, so that a node
    // literally named `label.001` keeps its name.
    let mut first_holder: HashSet<&str> = HashSet::new();
    let firsts: Vec<bool> = given.iter().map(|n| first_holder.insert(n)).collect();
    for (name, &first) in given.iter().zip(&firsts) {
        if first {
            taken.insert(name.clone());
        }
    }
    let mut renamed = Vec::new();
    let names = given
        .iter()
        .zip(&firsts)
        .map(|(name, &first)| {
            if first {
                return name.clone();
            }
            let unique = (1u32..)
                .map(|k| format!("{name}.{k:03}"))
                .find(|candidate| !taken.contains(candidate))
                .unwrap_or_else(|| name.clone());
            taken.insert(unique.clone());
            renamed.push(unique.clone());
            unique
        })
        .collect();
    let note = (!renamed.is_empty()).then(|| {
        let shown: Vec<&str> = renamed.iter().take(6).map(String::as_str).collect();
        format!(
            "{} nodes share a name with an earlier node; they are named with a suffix, as \
             Blender names copies: {}{}",
            renamed.len(),
            shown.join(", "),
            if renamed.len() > shown.len() {
                ", …"
            } else {
                ""
            }
        )
    });
    (names, note)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names_of(json: &str) -> (Vec<String>, Option<String>) {
        let gltf = gltf::Gltf::from_slice(json.as_bytes()).expect("valid glTF");
        unique_node_names(&gltf)
    }

    #[test]
    fn copies_get_blender_style_suffixes_and_a_given_suffix_is_kept() {
        let (names, note) = names_of(
            r#"{"asset":{"version":"2.0"},"nodes":[{"name":"label"},{"name":"label"},
                {"name":"label.001"},{"name":"label"},{}]}"#,
        );
        assert_eq!(
            names,
            ["label", "label.002", "label.001", "label.003", "node4"]
        );
        let note = note.expect("a note");
        assert!(note.starts_with("2 nodes"), "{note}");
        let (unique, none) =
            names_of(r#"{"asset":{"version":"2.0"},"nodes":[{"name":"a"},{"name":"b"}]}"#);
        assert_eq!(unique, ["a", "b"]);
        assert!(none.is_none());
    }
}
