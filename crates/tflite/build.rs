//! Embeds MediaPipe's hand landmark network when `models/hands-mediapipe/` holds its export
//! (cfg `shipped_mediapipe_hands`; `egomocap import mediapipe-hands` writes it).
fn main() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/hands-mediapipe");
    println!("cargo:rustc-check-cfg=cfg(shipped_mediapipe_hands)");
    println!("cargo:rerun-if-changed={}", dir.display());
    let files = [
        "hand-landmark-full.plan.json",
        "hand-landmark-full.safetensors",
        "MODEL_CARD.md",
    ];
    for f in files {
        // A path that does not exist would make cargo rerun this script on every build.
        if dir.join(f).exists() {
            println!("cargo:rerun-if-changed={}", dir.join(f).display());
        }
    }
    if files.iter().all(|f| dir.join(f).exists()) {
        println!("cargo:rustc-cfg=shipped_mediapipe_hands");
    }
}
