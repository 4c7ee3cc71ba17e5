//! `egomocap demo`: the whole pipeline with the shipped models, nothing to download
//! (`egomocap_viz::demo` draws and scores it).

use anyhow::Result;
use egomocap_geometry::FisheyeCamera;

use crate::args::DemoArgs;

pub fn run(args: &DemoArgs) -> Result<()> {
    let cam = crate::io::camera(&args.calib)?;
    let (w, h) = cam.image_size();
    eprintln!(
        "rendering a {w}×{h} checkered room through the fisheye lens ({}² rays per pixel)…",
        args.samples
    );
    // The synthetic data generator's picture, if the shared mocap is beside the repository.
    let jog = std::path::Path::new("../shared/data/mocap/deepmimic/humanoid3d_jog.txt");
    let say = egomocap_viz::demo::Say {
        out: &|line| println!("{line}"),
        note: &|line| eprintln!("{line}"),
    };
    egomocap_viz::demo::run(
        &args.out,
        &cam,
        args.samples,
        jog.exists().then_some(jog),
        &say,
    )
    .map_err(anyhow::Error::from_boxed)?;
    println!(
        "Your own footage: `egomocap capture --input FRAMES_DIR --out poses.npz --sheet sheet.png` \
         (README, \"Your own footage\")."
    );
    Ok(())
}
