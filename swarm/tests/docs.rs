//! Every swarm file shown in docs/swarm.md parses as a swarm file and validates, so the docs
//! cannot drift from the schema (a renamed or removed field fails here).

use std::path::Path;

use vavswarm_swarm::SwarmFile;

fn doc() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/swarm.md");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// The fenced TOML blocks, in order.
fn toml_blocks(text: &str) -> Vec<String> {
    text.split("```toml\n")
        .skip(1)
        .filter_map(|rest| rest.split_once("```").map(|(b, _)| b.to_string()))
        .collect()
}

#[test]
fn every_swarm_file_in_the_docs_parses_and_validates() {
    let blocks = toml_blocks(&doc());
    assert!(
        blocks.len() >= 10,
        "{} TOML blocks in docs/swarm.md",
        blocks.len()
    );
    for (i, block) in blocks.iter().enumerate() {
        toml::from_str::<SwarmFile>(block)
            .unwrap_or_else(|e| panic!("block {} of docs/swarm.md: {e}\n{block}", i + 1));
        // A checkpoint shown as a placeholder (`runs/<an mpc training>/...`) is given a
        // folder here that holds the file of its kind, as a training would have left it.
        let tmp = tempfile::tempdir().unwrap();
        let concrete: String = block
            .lines()
            .map(|line| match line.split_once("checkpoint = \"") {
                Some((key, rest)) if !key.starts_with('#') && rest.contains('<') => {
                    for file in ["mpc-model.json", "learner.json", "maddpg.json"] {
                        std::fs::write(tmp.path().join(file), "{}").unwrap();
                    }
                    let (_, comment) = rest.split_once('"').unwrap();
                    format!(
                        "{key}checkpoint = {:?}{comment}\n",
                        tmp.path().display().to_string()
                    )
                }
                _ => format!("{line}\n"),
            })
            .collect();
        let swarm: SwarmFile = toml::from_str(&concrete).unwrap();
        swarm
            .validate()
            .unwrap_or_else(|e| panic!("block {} of docs/swarm.md: {e:#}\n{block}", i + 1));
    }
}
