//! What the integration tests share: the IPOPT references they compare
//! against.

/// An IPOPT solution of a gallery problem (`references/*.json`, written by
/// the CasADi script of the same name): its objective, iterations and
/// trajectories (`x[k]`, `u[k]`).
pub struct Reference {
    /// The objective at IPOPT's solution.
    pub objective: f64,
    /// IPOPT's iterations.
    pub iterations: u64,
    /// The states, one row per stage `0..=N`.
    pub x: Vec<Vec<f64>>,
    /// The controls, one row per stage `0..N`.
    pub u: Vec<Vec<f64>>,
}

/// Reads `references/{file}.json`, or its entry `key` where the file holds
/// several (the chains, one per number of masses).
pub fn reference(file: &str, key: Option<&str>) -> Reference {
    let path = format!("{}/../references/{file}.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let all: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    let v = key.map_or(&all, |k| &all[k]);
    let rows = |name: &str| -> Vec<Vec<f64>> {
        let table = v[name].as_array().unwrap_or_else(|| panic!("{path}: no `{name}`"));
        table.iter().map(|r| r.as_array().expect("a row").iter().map(|e| e.as_f64().expect("a number")).collect()).collect()
    };
    Reference {
        objective: v["objective"].as_f64().unwrap_or_else(|| panic!("{path}: no objective")),
        iterations: v["iterations"].as_u64().unwrap_or(0),
        x: rows("x"),
        u: rows("u"),
    }
}
