use nalgebra::{Matrix4, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};
use proptest::prelude::*;

use super::*;

/// Horn's closed-form absolute orientation (1987): the rotation is the unit quaternion of the
/// largest eigenvalue of a 4×4 symmetric matrix built from the cross-covariance; the scale is
/// then the least-squares one for `s·R·x1 ≈ x2`. Independent of the SVD used by the code.
fn horn_align(pred: &[Joint], gt: &[Joint]) -> Vec<Joint> {
    let n = pred.len() as f64;
    let mu1: Joint = pred.iter().sum::<Joint>() / n;
    let mu2: Joint = gt.iter().sum::<Joint>() / n;
    let mut s = [[0.0f64; 3]; 3];
    for (a, b) in pred.iter().zip(gt) {
        let (x, y) = (a - mu1, b - mu2);
        for i in 0..3 {
            for j in 0..3 {
                s[i][j] += x[i] * y[j];
            }
        }
    }
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = s;
    let m = Matrix4::new(
        sxx + syy + szz,
        syz - szy,
        szx - sxz,
        sxy - syx,
        syz - szy,
        sxx - syy - szz,
        sxy + syx,
        szx + sxz,
        szx - sxz,
        sxy + syx,
        -sxx + syy - szz,
        syz + szy,
        sxy - syx,
        szx + sxz,
        syz + szy,
        -sxx - syy + szz,
    );
    let eig = SymmetricEigen::new(m);
    let best = eig.eigenvalues.imax();
    let q = eig.eigenvectors.column(best);
    let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    let r = rot.to_rotation_matrix();
    let num: f64 = pred
        .iter()
        .zip(gt)
        .map(|(a, b)| (r * (a - mu1)).dot(&(b - mu2)))
        .sum();
    let den: f64 = pred.iter().map(|a| (a - mu1).norm_squared()).sum();
    let scale = num / den;
    pred.iter().map(|a| r * (a - mu1) * scale + mu2).collect()
}

fn body_pose(seed: u64) -> Vec<Joint> {
    // A plausible egocentric body (neck near the camera, feet ~1.4 m away) with seeded jitter.
    let base = [
        [0.02, 0.31, 0.16],
        [0.20, 0.30, 0.20],
        [0.28, 0.35, 0.45],
        [0.25, 0.14, 0.51],
        [-0.16, 0.30, 0.20],
        [-0.25, 0.36, 0.45],
        [-0.21, 0.18, 0.54],
        [0.12, 0.25, 0.70],
        [0.16, 0.22, 1.05],
        [0.18, 0.20, 1.32],
        [0.20, 0.18, 1.39],
        [-0.10, 0.25, 0.70],
        [-0.11, 0.22, 1.05],
        [-0.11, 0.20, 1.32],
        [-0.11, 0.18, 1.39],
    ];
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    base.iter()
        .map(|b| {
            Joint::new(
                b[0] + 0.05 * next(),
                b[1] + 0.05 * next(),
                b[2] + 0.05 * next(),
            )
        })
        .collect()
}

fn transform(
    pose: &[Joint],
    axis: Vector3<f64>,
    angle: f64,
    scale: f64,
    shift: Vector3<f64>,
) -> Vec<Joint> {
    let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
    pose.iter().map(|p| r * p * scale + shift).collect()
}

#[test]
fn mpjpe_is_the_mean_euclidean_distance() {
    let gt = vec![Joint::zeros(), Joint::new(1.0, 0.0, 0.0)];
    let pred = vec![Joint::new(0.0, 3.0, 4.0), Joint::new(1.0, 0.0, 1.0)];
    assert_eq!(mpjpe(&pred, &gt), (5.0 + 1.0) / 2.0);
}

#[test]
fn procrustes_undoes_a_similarity_transform() {
    let gt = body_pose(1);
    let pred = transform(
        &gt,
        Vector3::new(0.3, -1.0, 0.4),
        0.9,
        1.7,
        Vector3::new(0.5, -0.2, 3.0),
    );
    let aligned = procrustes_align(&pred, &gt);
    assert!(mpjpe(&aligned, &gt) < 1e-12);
    let t = similarity_transform(&pred, &gt);
    assert!((t.scale - 1.0 / 1.7).abs() < 1e-12);
    assert!((t.rotation.determinant() - 1.0).abs() < 1e-12);
}

proptest! {
    #[test]
    fn procrustes_agrees_with_horns_quaternion_method(seed_a in 0u64..1000, seed_b in 0u64..1000,
            ax in -1.0f64..1.0, ay in -1.0f64..1.0, angle in -3.0f64..3.0, scale in 0.3f64..3.0) {
        prop_assume!(seed_a != seed_b && (ax.abs() + ay.abs()) > 0.1);
        let gt = body_pose(seed_a);
        let pred = transform(&body_pose(seed_b), Vector3::new(ax, ay, 0.5), angle, scale, Vector3::new(0.1, 0.2, -0.3));
        let ours = procrustes_align(&pred, &gt);
        let horn = horn_align(&pred, &gt);
        for (a, b) in ours.iter().zip(&horn) {
            prop_assert!((a - b).norm() < 1e-9, "{:?} vs {:?}", a, b);
        }
    }

    #[test]
    fn pa_never_increases_the_squared_error(seed_a in 0u64..1000, seed_b in 0u64..1000) {
        // Procrustes minimises the sum of squared distances (not the mean distance).
        let (p, g) = (body_pose(seed_a), body_pose(seed_b));
        let sq = |e: Vec<f64>| e.iter().map(|v| v * v).sum::<f64>();
        prop_assert!(sq(pa_joint_errors(&p, &g)) <= sq(joint_errors(&p, &g)) + 1e-12);
    }
}

#[test]
fn degenerate_inputs_give_finite_defined_results() {
    let gt = body_pose(3);
    // Every predicted joint at one point: best scale 0, everything lands on gt's centroid.
    let collapsed = vec![Joint::new(1.0, 2.0, 3.0); 15];
    let aligned = procrustes_align(&collapsed, &gt);
    let mu: Joint = gt.iter().sum::<Joint>() / 15.0;
    assert!(aligned.iter().all(|a| (a - mu).norm() < 1e-12));
    // Ground truth collapsed: the prediction is pulled onto it (scale 0), error 0.
    let flat_gt = vec![Joint::new(0.0, 0.0, 1.0); 15];
    let errs = pa_joint_errors(&gt, &flat_gt);
    assert!(errs.iter().all(|e| e.is_finite() && *e < 1e-12));
    // Collinear joints (rank-1 covariance).
    let line: Vec<Joint> = (0..15)
        .map(|i| Joint::new(i as f64 * 0.1, 0.0, 1.0))
        .collect();
    assert!(pa_joint_errors(&line, &gt).iter().all(|e| e.is_finite()));
    assert!(pa_joint_errors(&gt, &line).iter().all(|e| e.is_finite()));
    // Zero-length bones in BA.
    let ba = ba_joint_errors(&collapsed, &gt);
    assert!(ba.iter().all(|e| e.is_finite()));
}

#[test]
fn reflections_are_not_aligned_away() {
    let gt = body_pose(4);
    let mirrored: Vec<Joint> = gt.iter().map(|p| Joint::new(-p.x, p.y, p.z)).collect();
    let t = similarity_transform(&mirrored, &gt);
    assert!(
        (t.rotation.determinant() - 1.0).abs() < 1e-12,
        "a proper rotation, not a reflection"
    );
    let err = mean(&pa_joint_errors(&mirrored, &gt));
    assert!(
        err > 1e-3 && err.is_finite(),
        "a mirrored body keeps an error: {err}"
    );
    // Horn's method, which cannot reflect either, agrees.
    let horn = horn_align(&mirrored, &gt);
    assert!((mean(&joint_errors(&horn, &gt)) - err).abs() < 1e-9);
}

#[test]
fn standard_bones_have_mean3d_lengths_and_keep_directions() {
    let pose = body_pose(5);
    let rebuilt = rescale_to_standard_bones(&pose);
    assert_eq!(rebuilt[0], pose[0]);
    for i in 1..15 {
        let p = BODY_PARENTS[i];
        let len = (rebuilt[i] - rebuilt[p]).norm();
        assert!(
            (len - BODY_BONE_LENGTHS_MM[i] / 1000.0).abs() < 1e-12,
            "bone {i}: {len}"
        );
        let d0 = (pose[i] - pose[p]).normalize();
        let d1 = (rebuilt[i] - rebuilt[p]).normalize();
        assert!((d0 - d1).norm() < 1e-12);
    }
    // A body that differs only in bone lengths has BA-MPJPE 0 but a PA-MPJPE above 0.
    let mut longer = pose.clone();
    for i in 1..15 {
        let p = BODY_PARENTS[i];
        let scale = 1.0 + 0.02 * i as f64;
        longer[i] = longer[p] + (pose[i] - pose[p]) * scale;
    }
    assert!(mean(&ba_joint_errors(&longer, &pose)) < 1e-12);
    assert!(mean(&pa_joint_errors(&longer, &pose)) > 1e-3);
}

#[test]
fn hand_mpjpe_is_wrist_aligned_and_counts_the_wrist() {
    let gt: Vec<Joint> = (0..21)
        .map(|i| Joint::new(i as f64 * 0.01, 0.0, 0.5))
        .collect();
    // Translated by 10 cm and one fingertip 21 mm off: root-aligned error = 21 mm / 21 joints.
    let mut pred: Vec<Joint> = gt.iter().map(|p| p + Joint::new(0.1, 0.0, 0.0)).collect();
    pred[4].y += 0.021;
    let m = SequenceMetrics::evaluate(&[pred], &[gt], SkeletonKind::Hand).unwrap();
    assert!((m.mpjpe - 0.001).abs() < 1e-12, "{}", m.mpjpe);
    assert_eq!(m.per_joint_mpjpe[0], 0.0);
    assert!(m.ba_mpjpe.is_none());
}

#[test]
fn sequence_metrics_check_their_input() {
    let a = vec![body_pose(1), body_pose(2)];
    let b = vec![body_pose(3), body_pose(4)];
    let m = SequenceMetrics::evaluate(&a, &b, SkeletonKind::Body).unwrap();
    assert_eq!(m.frames, 2);
    let want = (mpjpe(&a[0], &b[0]) + mpjpe(&a[1], &b[1])) / 2.0;
    assert!((m.mpjpe - want).abs() < 1e-12);
    assert_eq!(m.per_joint_mpjpe.len(), 15);
    assert!(m.ba_mpjpe.unwrap() > 0.0);

    let err = SequenceMetrics::evaluate(&a[..1], &b, SkeletonKind::Body).unwrap_err();
    assert!(matches!(err, MetricError::ShapeMismatch { .. }), "{err}");
    assert_eq!(
        SequenceMetrics::evaluate(&[], &[], SkeletonKind::Body),
        Err(MetricError::Empty)
    );
    let mut bad = a.clone();
    bad[1][7].y = f64::NAN;
    let err = SequenceMetrics::evaluate(&bad, &b, SkeletonKind::Body).unwrap_err();
    assert_eq!(
        err,
        MetricError::NonFinite {
            which: "prediction",
            frame: 1,
            joint: 7
        }
    );
    assert!(err.to_string().contains("frame 1 joint 7"));
    let err = SequenceMetrics::evaluate(&a, &b, SkeletonKind::Hand).unwrap_err();
    assert!(matches!(
        err,
        MetricError::WrongJointCount {
            want: 21,
            got: 15,
            ..
        }
    ));
}
