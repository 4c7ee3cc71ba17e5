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
        let row = match role.shipped() {
            None => None,
            Some(s) => Some((
                s,
                s.counts()
                    .map_err(|e| anyhow::anyhow!("the embedded {role}'s weights: {e}"))?,
            )),
        };
        rows.push((role, row));
    }
    if args.json {
        let json: Vec<serde_json::Value> = rows
            .iter()
            .map(|(role, row)| {
                let mut v = serde_json::json!({
                    "model": role.name(),
                    "role": role.to_string(),
                    "folder": role.folder(),
                    "embedded": row.is_some(),
                });
                if let Some((s, c)) = row {
                    v["preset"] = serde_json::json!(s.preset());
                    v["parameters"] = c.parameters.into();
                    v["running_statistics"] = c.statistics.into();
                    v["tensors"] = c.tensors.into();
                    v["weights_bytes"] = s.weights.len().into();
                    v["card_title"] = serde_json::json!(s.title());
                }
                v
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&json)?);
        return Ok(());
    }
    for (role, row) in &rows {
        let Some((s, c)) = row else {
            println!(
                "{:<18} not in this build ({}/ was missing)",
                role.to_string(),
                role.folder()
            );
            continue;
        };
        println!(
            "{:<18} {:<12} {:>10} parameters (+{} running statistics), {:.1} MB, {}",
            role.to_string(),
            s.preset().as_deref().unwrap_or("-"),
            thousands(c.parameters as u64),
            thousands(c.statistics as u64),
            s.weights.len() as f64 / 1e6,
            role.folder(),
        );
        if let Some(title) = s.title() {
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
