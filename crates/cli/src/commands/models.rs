//! `egomocap models`: the models built into this binary, or one model's card.

use anyhow::Result;
use egomocap_nets::shipped::Role;

use crate::args::ModelsArgs;
use crate::bad_input;

pub fn run(args: &ModelsArgs) -> Result<()> {
    if let Some(name) = &args.card {
        let role = Role::ALL
            .into_iter()
            .find(|r| r.name() == name)
            .ok_or_else(|| bad_input!("--card {name}: no such model"))?;
        let card = role.shipped().and_then(|s| s.card).ok_or_else(|| {
            bad_input!(
                "this build embeds no card for the {role} ({}/MODEL_CARD.md was missing)",
                role.folder()
            )
        })?;
        print!("{card}");
        return Ok(());
    }
    let mut rows = Vec::new();
    for role in Role::ALL {
        let Some(s) = role.shipped() else {
            rows.push(serde_json::json!({
                "model": role.name(), "role": role.to_string(), "folder": role.folder(),
                "embedded": false,
            }));
            continue;
        };
        let counts = s
            .counts()
            .map_err(|e| anyhow::anyhow!("the embedded {role}'s weights: {e}"))?;
        rows.push(serde_json::json!({
            "model": role.name(),
            "role": role.to_string(),
            "folder": role.folder(),
            "embedded": true,
            "preset": s.preset(),
            "parameters": counts.parameters,
            "running_statistics": counts.statistics,
            "tensors": counts.tensors,
            "weights_bytes": s.weights.len(),
            "card_title": s.title(),
        }));
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    for r in &rows {
        let text = |k: &str| r[k].as_str().unwrap_or("").to_string();
        if r["embedded"] != true {
            println!(
                "{:<18} not in this build ({}/ was missing)",
                text("role"),
                text("folder")
            );
            continue;
        }
        let count = |k: &str| r[k].as_u64().unwrap_or(0);
        println!(
            "{:<18} {:<12} {:>10} parameters (+{} running statistics), {:.1} MB, {}",
            text("role"),
            r["preset"].as_str().unwrap_or("-"),
            thousands(count("parameters")),
            thousands(count("running_statistics")),
            count("weights_bytes") as f64 / 1e6,
            text("folder"),
        );
        if let Some(title) = r["card_title"].as_str() {
            println!("{:<18} {title}", "");
        }
    }
    println!("(egomocap models --card body|hand-detector|hand-pose|prior prints a model's card)");
    Ok(())
}

/// `1234567` as `1,234,567`.
fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_are_grouped_by_three() {
        for (n, want) in [
            (0, "0"),
            (999, "999"),
            (1000, "1,000"),
            (3_099_137, "3,099,137"),
        ] {
            assert_eq!(thousands(n), want);
        }
    }
}
