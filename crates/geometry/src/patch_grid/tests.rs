use super::*;
use crate::camera::test_support::cam_01_12;
use crate::pattern::{Plane, Scene, Texture};
use crate::sampling::BilinearPlan;
use crate::Point3;

/// The reference prints g to 6 decimals, so agreement can only be asked to half a unit of the
/// last digit: 5e-7 in g, i.e. 2.6e-4 px at 512 px per unit.
const G_TOL: f64 = 5.0e-7 + 1e-12;

fn check_corners(grid: &PatchGrid, n: usize, want: [(f64, f64); 4]) {
    let g = grid.normalised();
    let m = grid.spec.patch_size;
    let at = |r: usize, k: usize| g[(n * m + r) * m + k];
    for ((r, k), (wx, wy)) in [(0, 0), (0, m - 1), (m - 1, 0), (m - 1, m - 1)]
        .into_iter()
        .zip(want)
    {
        let got = at(r, k);
        assert!(
            (got.x - wx).abs() <= G_TOL && (got.y - wy).abs() <= G_TOL,
            "patch {n} [{r},{k}]: got ({:.7}, {:.7}), want ({wx}, {wy})",
            got.x,
            got.y
        );
        // The same check in full-resolution pixels: u = 512 g_x + 640, v = 512 g_y + 512.
        let px = grid.pixels[(n * m + r) * m + k];
        assert!((px.x - (512.0 * wx + 640.0)).abs() <= 512.0 * G_TOL);
        assert!((px.y - (512.0 * wy + 512.0)).abs() <= 512.0 * G_TOL);
    }
}

#[test]
fn paper_grid_matches_reference_values_for_l_0_2() {
    let grid = PatchGridSpec::default().build(&cam_01_12()).unwrap();
    assert_eq!(grid.pixels.len(), 256 * 16 * 16);
    check_corners(
        &grid,
        0,
        [
            (-1.448080, -0.468209),
            (-0.275517, -1.331534),
            (-1.124310, -0.513865),
            (-0.640420, -0.985518),
        ],
    );
    check_corners(
        &grid,
        136,
        [
            (-0.048975, -0.048730),
            (0.173271, -0.051091),
            (-0.051358, 0.172246),
            (0.172583, 0.176292),
        ],
    );
    check_corners(
        &grid,
        255,
        [
            (0.657402, 0.986725),
            (1.113162, 0.437776),
            (0.229194, 1.388754),
            (1.456492, 0.403405),
        ],
    );
}

#[test]
fn base_config_grid_matches_reference_values_for_l_0_1() {
    let spec = PatchGridSpec {
        half_extent: 0.1,
        ..PatchGridSpec::default()
    };
    let grid = spec.build(&cam_01_12()).unwrap();
    check_corners(
        &grid,
        136,
        [
            (0.005882, 0.005551),
            (0.119330, 0.005149),
            (0.004906, 0.118842),
            (0.118796, 0.120151),
        ],
    );
}

#[test]
fn centre_rays_and_patch_order_match_reference() {
    let spec = PatchGridSpec::default();
    let grid = spec.build(&cam_01_12()).unwrap();
    let close = |a: Point3, b: [f64; 3]| (a - Point3::from(b)).abs().max() < 1e-6;
    assert!(
        close(grid.frames[0].ray, [-0.336243, -0.366424, -0.867568]),
        "{:?}",
        grid.frames[0].ray
    );
    assert!(
        close(grid.frames[136].ray, [0.194910, 0.056167, 0.979212]),
        "{:?}",
        grid.frames[136].ray
    );
    // n = j·16 + i: patch 17 is column 1, row 1, centred on (224, 96).
    assert_eq!(
        spec.centre_and_up((1280, 1024), 1, 1).0,
        crate::Pixel::new(224.0, 96.0)
    );
    assert_eq!(
        spec.centre_and_up((1280, 1024), 0, 0),
        (
            crate::Pixel::new(160.0, 32.0),
            crate::Pixel::new(160.0, 0.0)
        )
    );
}

#[test]
fn outside_share_matches_reference_percentages() {
    for (l, want) in [(0.1, 1.4), (0.2, 3.3)] {
        let spec = PatchGridSpec {
            half_extent: l,
            ..PatchGridSpec::default()
        };
        let g = spec.build(&cam_01_12()).unwrap().normalised();
        // "values": each of g_x and g_y counts on its own.
        let outside: usize = g
            .iter()
            .map(|p| usize::from(p.x.abs() > 1.0) + usize::from(p.y.abs() > 1.0))
            .sum();
        let pct = 100.0 * outside as f64 / (2 * g.len()) as f64;
        assert!(
            (pct - want).abs() < 0.05,
            "l = {l}: {pct:.3} % outside, reference {want} %"
        );
    }
}

#[test]
fn frames_are_rotations() {
    let grid = PatchGridSpec::default().build(&cam_01_12()).unwrap();
    for f in &grid.frames {
        let r = f.rotation();
        assert!(
            (r.transpose() * r - nalgebra::Matrix3::identity())
                .abs()
                .max()
                < 1e-12
        );
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn any_grid_shape_and_image_size_builds() {
    let cam = crate::Resampled::new(
        cam_01_12(),
        crate::ImageTransform::resize((1280, 1024), (640, 512)),
    )
    .unwrap();
    let spec = PatchGridSpec {
        patches: 7,
        patch_size: 5,
        half_extent: 0.3,
    };
    let grid = spec.build(&cam).unwrap();
    assert_eq!(grid.pixels.len(), 49 * 25);
    // Centre sample of each patch (odd M) is the patch centre pixel up to the camera round trip.
    for j in 0..7 {
        for i in 0..7 {
            let (c, _) = spec.centre_and_up((640, 512), i, j);
            let p = grid.patch(j * 7 + i)[2 * 5 + 2];
            assert!((p - c).norm() < 0.01, "patch ({i}, {j}): {p:?} vs {c:?}");
        }
    }
    assert!(PatchGridSpec { patches: 0, ..spec }.build(&cam).is_err());
    assert!(PatchGridSpec {
        half_extent: f64::NAN,
        ..spec
    }
    .build(&cam)
    .is_err());
}

/// Column (sub-pixel) where a row of intensities crosses 0.5, if it crosses exactly once.
fn single_crossing(row: &[f32]) -> Option<f64> {
    let mut found = None;
    for k in 0..row.len() - 1 {
        let (a, b) = (row[k] - 0.5, row[k + 1] - 0.5);
        if (a < 0.0) != (b < 0.0) {
            if found.is_some() {
                return None;
            }
            found = Some(k as f64 + f64::from(a / (a - b)));
        }
    }
    found
}

/// Largest distance (sample units) of the edge points of a patch from their least-squares line,
/// over the rows where the edge crosses; `None` if fewer than 8 rows see it.
fn edge_straightness(samples: &[f32], m: usize) -> Option<f64> {
    let pts: Vec<(f64, f64)> = (0..m)
        .filter_map(|r| single_crossing(&samples[r * m..(r + 1) * m]).map(|c| (r as f64, c)))
        .collect();
    if pts.len() < 8 {
        return None;
    }
    let n = pts.len() as f64;
    let (mr, mc) = pts
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let srr: f64 = pts.iter().map(|p| (p.0 - mr).powi(2)).sum();
    let src: f64 = pts.iter().map(|p| (p.0 - mr) * (p.1 - mc)).sum();
    let slope = src / srr;
    Some(
        pts.iter()
            .map(|p| ((p.1 - mc) - slope * (p.0 - mr)).abs() / (1.0 + slope * slope).sqrt())
            .fold(0.0, f64::max),
    )
}

#[test]
fn straight_edges_come_out_straight_in_every_patch() {
    let cam = cam_01_12();
    // A floor 1.2 m ahead with one straight edge, tilted 30° so that it crosses many patches. The
    // edge is an 8 cm ramp so that its 0.5 level can be located to a fraction of a sample.
    let (a, b) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let scene = Scene {
        planes: vec![Plane {
            origin: Point3::new(0.05, 0.0, 1.2),
            axis_a: Point3::new(a, b, 0.0),
            axis_b: Point3::new(-b, a, 0.0),
            texture: Texture::Edge {
                colours: [[0, 0, 0], [255, 255, 255]],
                softness: 0.08,
            },
        }],
    };
    let image = scene.render(&cam, 3);
    let gray: Vec<f32> = image.pixels().map(|p| f32::from(p.0[0]) / 255.0).collect();

    let spec = PatchGridSpec {
        patch_size: 32,
        ..PatchGridSpec::default()
    };
    let grid = spec.build(&cam).unwrap();
    let plan = BilinearPlan::new(&grid.pixels, 1280, 1024);
    let samples = plan.sample_planar_grouped(&gray, 32 * 32);

    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for n in 0..256 {
        // Only patches that see nothing but the plane, away from its horizon (a hard edge
        // against the unlit background that bilinear sampling cannot locate to sub-sample accuracy).
        if !grid
            .patch(n)
            .iter()
            .all(|p| cam.pixel_to_ray(*p).is_ok_and(|r| r.z > 0.25))
        {
            continue;
        }
        if let Some(dev) = edge_straightness(&samples[n * 1024..(n + 1) * 1024], 32) {
            checked += 1;
            worst = worst.max(dev);
        }
    }
    assert!(checked >= 8, "the edge crossed only {checked} patches");
    assert!(
        worst < 0.03,
        "an undistorted edge bends by {worst:.4} samples"
    );

    // The test can fail: the same edge in axis-aligned pixel boxes of the fisheye image, sampled
    // at the same density near the rim of the circle, bends visibly.
    let mut raw_worst: f64 = 0.0;
    for n in 0..256 {
        let c = spec.centre_and_up((1280, 1024), n % 16, n / 16).0;
        let box_px: Vec<crate::Pixel> = (0..32)
            .flat_map(|r| {
                (0..32).map(move |k| c + crate::Pixel::new(k as f64 - 15.5, r as f64 - 15.5) * 8.0)
            })
            .collect();
        let s = BilinearPlan::new(&box_px, 1280, 1024).sample_planar_grouped(&gray, 1024);
        if !box_px
            .iter()
            .all(|p| cam.pixel_to_ray(*p).is_ok_and(|r| r.z > 0.25))
        {
            continue;
        }
        if let Some(dev) = edge_straightness(&s, 32) {
            raw_worst = raw_worst.max(dev);
        }
    }
    eprintln!("tangent patches: {worst:.4} samples; fisheye boxes: {raw_worst:.4} samples");
    assert!(
        raw_worst > 0.09,
        "fisheye boxes bend by only {raw_worst:.4} samples"
    );
}

/// The 01_12 lens with its principal point moved onto the vertical line the patch centres are
/// symmetric about (u = 640).
fn symmetric_camera() -> crate::OcamCalib {
    let cam = cam_01_12();
    cam.with_principal_point(Pixel::new(640.0, cam.principal_point().y))
        .unwrap()
}

#[test]
fn mirrored_grid_of_a_symmetric_camera_reads_the_mirror_patch_reversed() {
    // For a camera symmetric about u = 640, the mirror image of the world is the image flipped
    // about that line: patch (i, j) of the mirrored grid must read patch (N−1−i, j) of the
    // plain grid, sample columns reversed. This holds only if the tangent frames, their right
    // vectors and the sample offsets are all symmetric, which `mirrored` does not use.
    let cam = symmetric_camera();
    let spec = PatchGridSpec::default();
    let grid = spec.build(&cam).unwrap();
    let mirrored = grid.mirrored(&cam).unwrap();
    let (n, m) = (spec.patches, spec.patch_size);
    let mut worst = 0.0f64;
    for j in 0..n {
        for i in 0..n {
            for r in 0..m {
                for k in 0..m {
                    let got = mirrored.pixels[((j * n + i) * m + r) * m + k];
                    let want = grid.pixels[((j * n + (n - 1 - i)) * m + r) * m + (m - 1 - k)];
                    worst = worst.max((got - want).norm());
                }
            }
        }
    }
    assert!(worst < 1e-6, "worst difference {worst} px");
}

#[test]
fn mirrored_grid_of_the_01_12_camera_reflects_about_its_principal_point() {
    // The OCamCalib model is radial about the principal point, so mirroring a ray (x → −x)
    // moves its pixel to u' = 2·cx − u at the same v: about the principal point (cx = 614.67),
    // not the image centre line an image flip reflects about (u = 639.5), 50 px apart.
    let cam = cam_01_12();
    let grid = PatchGridSpec::default().build(&cam).unwrap();
    let mirrored = grid.mirrored(&cam).unwrap();
    let cx = cam.principal_point().x;
    assert!((cx - 614.67).abs() < 0.01);
    let worst = grid
        .pixels
        .iter()
        .zip(&mirrored.pixels)
        .map(|(p, q)| (q.x - (2.0 * cx - p.x)).abs().max((q.y - p.y).abs()))
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "worst {worst} px");
}

#[test]
fn rolled_grid_of_the_01_12_camera_turns_the_pixels_about_the_principal_point() {
    // Rolling the rays by a about z turns each ray's image-plane direction by a, and the
    // radial lens keeps its distance from the principal point: every sample's pixel turns by a
    // about the principal point (x towards y, which is image right towards image down).
    let cam = cam_01_12();
    let grid = PatchGridSpec::default().build(&cam).unwrap();
    let a = 7f64.to_radians();
    let rolled = grid.viewed_through(&cam, &PatchGrid::roll(a)).unwrap();
    let c = cam.principal_point();
    let (s, co) = a.sin_cos();
    let worst = grid
        .pixels
        .iter()
        .zip(&rolled.pixels)
        .map(|(p, q)| {
            let d = p - c;
            (q - (c + Pixel::new(co * d.x - s * d.y, s * d.x + co * d.y))).norm()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "worst {worst} px");
    // No roll is the plain grid; a roll and its opposite are different grids.
    let none = grid.viewed_through(&cam, &PatchGrid::roll(0.0)).unwrap();
    let off = none
        .pixels
        .iter()
        .zip(&grid.pixels)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max);
    assert!(off < 1e-9, "{off} px");
    let back = grid.viewed_through(&cam, &PatchGrid::roll(-a)).unwrap();
    assert!((back.pixels[0] - rolled.pixels[0]).norm() > 1.0);
}

/// An equidistant lens (f = 300 px) whose principal point is the image centre, where a
/// one-patch grid puts its patch.
fn axis_centred_equidistant() -> crate::camera::KannalaBrandt {
    crate::camera::KannalaBrandt::new(
        "eq",
        (501, 501),
        (300.0, 300.0),
        Pixel::new(250.5, 250.5),
        [0.0; 4],
        None,
    )
    .unwrap()
}

#[test]
fn sample_spacing_of_a_lattice_is_its_step() {
    // Two patches of 3×3 samples on lattices of steps 3 and 0.5 px: the mean neighbour
    // distance is the step whatever the patches' positions.
    let spec = PatchGridSpec {
        patches: 1,
        patch_size: 3,
        half_extent: 0.2,
    };
    let mut grid = spec.build(&axis_centred_equidistant()).unwrap();
    grid.pixels = (0..3)
        .flat_map(|r| (0..3).map(move |k| Pixel::new(100.0 + 3.0 * k as f64, 7.0 + 3.0 * r as f64)))
        .collect();
    assert_eq!(grid.sample_spacing(), vec![3.0]);
    grid.spec.patch_size = 1;
    grid.pixels.truncate(1);
    assert_eq!(grid.sample_spacing(), vec![0.0]);
}

#[test]
fn sample_spacing_of_an_equidistant_lens_follows_the_angles() {
    // One patch centred on the optical axis of an equidistant lens (r = f·θ, f = 300 px):
    // the sample at tangent offsets (a, b) lands at f·atan(ρ)/ρ·(a, b) from the principal
    // point, ρ = √(a² + b²); the expected spacing is computed from that formula here.
    let cam = axis_centred_equidistant();
    let (m, l) = (5usize, 0.3);
    let spec = PatchGridSpec {
        patches: 1,
        patch_size: m,
        half_extent: l,
    };
    let got = spec.build(&cam).unwrap().sample_spacing();
    let s: Vec<f64> = (0..m)
        .map(|i| -l + 2.0 * l * i as f64 / (m - 1) as f64)
        .collect();
    let at = |r: usize, k: usize| {
        let rho = s[k].hypot(s[r]);
        let scale = if rho == 0.0 {
            300.0
        } else {
            300.0 * rho.atan() / rho
        };
        Pixel::new(scale * s[k], scale * s[r])
    };
    let (mut sum, mut count) = (0.0, 0);
    for r in 0..m {
        for k in 0..m {
            if k + 1 < m {
                sum += (at(r, k + 1) - at(r, k)).norm();
                count += 1;
            }
            if r + 1 < m {
                sum += (at(r + 1, k) - at(r, k)).norm();
                count += 1;
            }
        }
    }
    let want = sum / count as f64;
    assert!((got[0] - want).abs() < 1e-9, "got {}, want {want}", got[0]);
    // Below the tangent plane's own step 300·0.15 = 45 px: the lens compresses off-axis rays.
    assert!(want < 45.0 && want > 40.0, "{want}");
}
