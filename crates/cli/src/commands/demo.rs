//! `egomocap demo`: renders a checkered room through the fisheye lens and writes what FisheyeViT
//! sees — the undistorted patch mosaic — plus the patch grid drawn on the fisheye image.

use anyhow::Result;
use egomocap_geometry::pattern::Scene;
use egomocap_geometry::FisheyeCamera;

use crate::args::{DemoArgs, GridArgs, PatchSource};
use crate::draw;
use crate::io;

/// Patches (column, row) spread over the image circle for the detail sheet: centre, middle ring, rim.
const DETAIL_PICKS: [(usize, usize); 16] = [
    (2, 2),
    (6, 1),
    (9, 1),
    (13, 2),
    (1, 6),
    (6, 6),
    (9, 6),
    (14, 6),
    (1, 9),
    (6, 9),
    (9, 9),
    (14, 9),
    (2, 13),
    (6, 14),
    (9, 14),
    (13, 13),
];

pub fn run(args: &DemoArgs) -> Result<()> {
    let cam = io::camera(&args.calib)?;
    let (w, h) = cam.image_size();
    eprintln!(
        "rendering a {w}×{h} checkered room through the fisheye lens ({}² rays per pixel)…",
        args.samples
    );
    let fisheye = Scene::checker_room().render(&cam, args.samples);
    let grid = super::patch_grid::build(
        &cam,
        &GridArgs {
            patches: 16,
            patch_size: 16,
            half_extent: 0.2,
        },
    )?;
    let pre = super::undistort::preprocess_for(&cam)?;
    let masked = pre.crop_circle(&fisheye)?;

    let out = &args.out;
    let files = [
        ("fisheye.png", fisheye.clone(), "the rendered fisheye image"),
        (
            "patches_network.png",
            draw::zoom(
                &super::undistort::mosaic(&pre, &masked, &grid, PatchSource::Network),
                3,
            ),
            "the 16×16 undistorted patches the network sees (256² input, 3× zoom)",
        ),
        (
            "patches_full.png",
            draw::zoom(
                &super::undistort::mosaic(&pre, &masked, &grid, PatchSource::Full),
                3,
            ),
            "the same patches sampled from the full-resolution image (3× zoom)",
        ),
        (
            "patches_detail.png",
            super::undistort::detail_sheet(&cam, &masked, &grid, &DETAIL_PICKS, 128)?,
            "16 patches across the image at 128² samples: every edge is straight",
        ),
        (
            "patch_grid_overlay.png",
            super::undistort::overlay(&cam, &pre, &fisheye, &grid),
            "every patch's outline on the fisheye image",
        ),
    ];
    for (name, img, what) in &files {
        let path = out.join(name);
        io::write_png(&path, img)?;
        println!("{:<40} {what}", path.display());
    }
    println!("Straight checker edges stay straight inside every patch: the tangent-plane sampling undoes the lens distortion.");
    // The synthetic data generator, if the shared mocap is beside the repository.
    let jog = std::path::PathBuf::from("../shared/data/mocap/deepmimic/humanoid3d_jog.txt");
    if jog.exists() {
        let path = out.join("synthetic_jog.png");
        let motion = crate::args::MotionArgs {
            file: jog,
            asf: None,
            character: None,
            bvh_scale: None,
        };
        super::mocap::view(&motion, &path, 6, 0, true)?;
        println!(
            "{:<40} a synthetic subject jogging, ray-traced from the head-mounted camera",
            path.display()
        );
    } else {
        println!("(../shared/data/mocap not found: skipping the synthetic-data picture)");
    }
    Ok(())
}
