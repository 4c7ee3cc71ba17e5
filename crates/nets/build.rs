//! Embeds the shipped models when `models/` holds them: the body network
//! (`models/body-small-deep/`, cfg `shipped_model`), the motion prior (`models/prior-small/`,
//! cfg `shipped_prior`), the hand-pose network (`models/hand-pose-small/`, cfg
//! `shipped_hand_pose`) and the hand detector (`models/hand-detector-small/`, cfg
//! `shipped_hand_detector`).
fn main() {
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    println!("cargo:rerun-if-changed={}", models.display());
    for (folder, files, cfg) in [
        (
            "body-small-deep",
            ["model.safetensors", "config.json"],
            "shipped_model",
        ),
        (
            "prior-small",
            ["model.safetensors", "prior.json"],
            "shipped_prior",
        ),
        (
            "hand-pose-small",
            ["model.safetensors", "config.json"],
            "shipped_hand_pose",
        ),
        (
            "hand-detector-small",
            ["model.safetensors", "config.json"],
            "shipped_hand_detector",
        ),
    ] {
        println!("cargo:rustc-check-cfg=cfg({cfg})");
        let dir = models.join(folder);
        for f in files {
            // A path that does not exist would make cargo rerun this script (and rebuild the
            // crate) on every build; `models/` itself is watched below for new folders.
            if dir.join(f).exists() {
                println!("cargo:rerun-if-changed={}", dir.join(f).display());
            }
        }
        if files.iter().all(|f| dir.join(f).exists()) {
            println!("cargo:rustc-cfg={cfg}");
        }
        // The card is embedded beside the model when there is one (`egomocap models`).
        println!("cargo:rustc-check-cfg=cfg({cfg}_card)");
        let card = dir.join("MODEL_CARD.md");
        if card.exists() {
            println!("cargo:rerun-if-changed={}", card.display());
            println!("cargo:rustc-cfg={cfg}_card");
        }
    }
}
