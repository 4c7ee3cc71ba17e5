//! Embeds the shipped body model when `models/body-small/` holds one.
fn main() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/body-small");
    println!("cargo:rustc-check-cfg=cfg(shipped_model)");
    println!(
        "cargo:rerun-if-changed={}",
        dir.join("model.safetensors").display()
    );
    println!(
        "cargo:rerun-if-changed={}",
        dir.join("config.json").display()
    );
    if dir.join("model.safetensors").exists() && dir.join("config.json").exists() {
        println!("cargo:rustc-cfg=shipped_model");
    }
}
