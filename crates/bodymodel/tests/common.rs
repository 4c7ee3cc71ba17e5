//! The real model, loaded once per test binary.

use egomocap_bodymodel::BodyModel;
use std::path::PathBuf;
use std::sync::OnceLock;

/// `shared/data/bodymodel` (or `$EGOMOCAP_BODYMODEL_DIR`).
pub fn data_dir() -> PathBuf {
    let p = std::env::var_os("EGOMOCAP_BODYMODEL_DIR").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/bodymodel"),
        PathBuf::from,
    );
    assert!(
        p.join("makehuman/mesh/base.obj").exists(),
        "these tests need the shared body model at {p:?} (see shared/data/DATA.md)"
    );
    p
}

pub fn model() -> &'static BodyModel {
    static M: OnceLock<BodyModel> = OnceLock::new();
    M.get_or_init(|| BodyModel::load(&data_dir()).expect("load the body model"))
}
