//! Unit tests of the pieces whose expected values are worked out by hand here; the readers and
//! protocols against Python-written fixtures are in tests/benchmark.rs.

use super::*;

#[test]
fn ego_id_formula_at_its_edges() {
    let s = SyncPoint { ego: 20, ext: 1000 };
    // d = ext_id − ext; ego_id = d + ego + ⌊d/1000⌋ + [d mod 1000 > 500], worked by hand.
    assert_eq!(ego_id(999, s), None); // before the sync point
    assert_eq!(ego_id(1000, s), Some(20)); // d = 0
    assert_eq!(ego_id(1500, s), Some(520)); // d = 500: 500 > 500 is false
    assert_eq!(ego_id(1501, s), Some(522)); // d = 501: +1
    assert_eq!(ego_id(1999, s), Some(1020)); // d = 999: 999 + 20 + 0 + 1
    assert_eq!(ego_id(2000, s), Some(1021)); // d = 1000: 1000 + 20 + 1 + 0
    assert_eq!(ego_id(3501, s), Some(2524)); // d = 2501: 2501 + 20 + 2 + 1
    assert_eq!(ego_id(i64::MIN, s), None); // no overflow panic
}

#[test]
fn kinds_round_trip_their_names() {
    for k in BenchmarkKind::ALL {
        assert_eq!(k.name().parse::<BenchmarkKind>(), Ok(k));
        assert_eq!(
            serde_json::to_string(&k).unwrap(),
            format!("\"{}\"", k.name())
        );
    }
    assert!("scene-ego".parse::<BenchmarkKind>().is_err());
}

#[test]
fn standard_layouts_name_the_reference_files() {
    let l = Layout::standard(BenchmarkKind::SceneEgo);
    assert_eq!(l.sequences.len(), 4);
    assert_eq!(l.sequences[2].labels, Path::new("diogo1/local_pose_gt.pkl"));
    assert_eq!(
        l.sequences[2].sync.as_deref(),
        Some(Path::new("diogo1/syn.json"))
    );
    let l = Layout::standard(BenchmarkKind::SceneEgoHands);
    assert_eq!(
        l.sequences[0].labels,
        Path::new("jian1/local_pose_gt_with_hand.pkl")
    );
    let l = Layout::standard(BenchmarkKind::GlobalEgo);
    // The frame ranges of reference-method §7's table.
    let ranges: Vec<(i64, i64)> = l.sequences.iter().map(|s| s.frames.unwrap()).collect();
    assert_eq!(
        ranges,
        [
            (557, 1857),
            (503, 3603),
            (600, 3400),
            (551, 3251),
            (438, 2738)
        ]
    );
    assert_eq!(l.sequences[0].images, Path::new("REC08102020/jian3/imgs"));
    assert_eq!(
        l.sequences[4].images,
        Path::new("REC23102020/studio-lingjie2/imgs")
    );
}

#[test]
fn published_numbers_are_the_papers() {
    // Typed in from paper-egowholemocap-cvpr2024.tex, Tables 1 and 2.
    let s = published(BenchmarkKind::SceneEgo);
    assert_eq!(
        (s[0].mpjpe_mm, s[0].pa_mpjpe_mm),
        (Some(64.19), Some(50.06))
    );
    assert_eq!(
        (s[1].mpjpe_mm, s[1].pa_mpjpe_mm),
        (Some(57.59), Some(46.55))
    );
    let h = published(BenchmarkKind::SceneEgoHands);
    assert_eq!((h[0].mpjpe_mm, h[1].mpjpe_mm), (Some(23.63), Some(19.37)));
    let g = published(BenchmarkKind::GlobalEgo);
    assert_eq!(
        (g[1].pa_mpjpe_mm, g[1].ba_mpjpe_mm),
        (Some(65.83), Some(53.47))
    );
    assert!(published(BenchmarkKind::EgoWholeBodyTest).is_empty());
}
