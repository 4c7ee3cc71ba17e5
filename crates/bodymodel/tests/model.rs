//! Loaders and shape space on the real MakeHuman data; expected values are DATA.md's (measured
//! there independently) or recomputed here from the raw files.

mod common;
use common::{data_dir, model};
use egomocap_bodymodel::{Shape, SubjectSampler};
use nalgebra::Vector3;
use std::collections::BTreeSet;
use std::io::Read;

#[test]
fn base_mesh_counts_match_data_md() {
    let m = &model().mesh;
    assert_eq!(m.positions.len(), 19158);
    assert_eq!(m.uvs.len(), 21334);
    assert_eq!(m.faces.len(), 18486);
    assert!(m.faces.iter().all(|f| f.len == 4));
    assert_eq!(m.groups.len(), 139);
    assert_eq!(model().skin_vertices, (0..13380).collect::<Vec<u32>>());
    assert_eq!(m.group_faces("body").count(), 13378);
    assert_eq!(
        m.group_vertices("joint-ground"),
        (19150..19158).collect::<Vec<u32>>()
    );
    // The nose tip is at z = +1.65: the body faces +Z.
    assert!(
        (m.positions[5134].z - 1.65).abs() < 0.01,
        "{}",
        m.positions[5134]
    );
    assert!(m
        .uvs
        .iter()
        .all(|uv| (0.0..=1.0).contains(&uv[0]) && (0.0..=1.0).contains(&uv[1])));
}

#[test]
fn rig_is_breadth_first_from_root() {
    let r = &model().rig;
    assert_eq!(r.bones.len(), 163);
    assert_eq!(r.joints.len(), 326);
    assert_eq!(r.bones[0].name, "root");
    let depth = |mut b: usize| {
        let mut d = 0;
        while let Some(p) = r.bones[b].parent {
            b = p;
            d += 1;
        }
        d
    };
    for (i, b) in r.bones.iter().enumerate().skip(1) {
        assert!(b.parent.unwrap() < i, "{} after its parent", b.name);
        assert!(
            depth(i) >= depth(i - 1),
            "{} breaks breadth-first order",
            b.name
        );
    }
    let spine = r.bone("spine05").unwrap();
    assert_eq!(r.bones[spine].parent, Some(0));
    let f = r.bone("finger2-1.L").unwrap();
    assert_eq!(r.bones[r.bones[f].parent.unwrap()].name, "metacarpal1.L");
}

/// The raw `.mhw` as (bone, vertex, weight) triples, read with serde_json's Value.
fn raw_weights() -> Vec<(String, usize, f64)> {
    let text =
        std::fs::read_to_string(data_dir().join("makehuman/rig/default_weights.mhw")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut out = Vec::new();
    for (bone, pairs) in v["weights"].as_object().unwrap() {
        for p in pairs.as_array().unwrap() {
            out.push((
                bone.clone(),
                p[0].as_u64().unwrap() as usize,
                p[1].as_f64().unwrap(),
            ));
        }
    }
    out
}

#[test]
fn weights_are_normalised_like_makehuman() {
    let m = model();
    let raw = raw_weights();
    assert_eq!(raw.len(), 57107);
    let w = &m.weights;
    assert_eq!(w.vertex_count(), 19158);
    let mut max_infl = 0;
    for v in 0..19158 {
        let s: f64 = w.of(v).map(|(_, x)| x).sum();
        assert!((s - 1.0).abs() < 1e-9, "vertex {v} sums to {s}");
        max_infl = max_infl.max(w.of(v).count());
    }
    assert_eq!(max_infl, 12);
    // Independent normalisation of a few vertices from the raw triples.
    for v in [0usize, 5134, 8451, 13379, 19157] {
        let mine: Vec<&(String, usize, f64)> = raw.iter().filter(|t| t.1 == v).collect();
        let total: f64 = mine.iter().map(|t| t.2).sum();
        for (bone, _, x) in &mine {
            let b = m.rig.bone(bone).unwrap();
            let want: f64 = mine
                .iter()
                .filter(|t| &t.0 == bone)
                .map(|t| t.2)
                .sum::<f64>()
                / total;
            assert!(
                (w.weight(v, b) - want).abs() < 1e-12,
                "vertex {v} bone {bone}: {x}"
            );
        }
    }
}

#[test]
fn macro_targets_loaded_and_missing_are_the_expected_ones() {
    let t = &model().macros;
    assert_eq!(t.targets.len(), 12 + 36 + 72 + 72 + 144);
    for name in &t.missing {
        let ok = name.contains("-baby")
            || name.contains("-child")
            || name.contains("/baby")
            || name.contains("/child")
            || name.starts_with("breast/male-")
            || name.contains("averagecup-averagefirmness");
        assert!(ok, "unexpectedly missing: {name}");
    }
    let empty: Vec<&String> = t
        .names
        .iter()
        .zip(&t.targets)
        .filter(|(_, x)| x.indices.is_empty())
        .map(|(n, _)| n)
        .collect();
    assert_eq!(empty.len(), 4, "{empty:?}");
    assert!(empty
        .iter()
        .all(|n| n.contains("averagemuscle-averageweight")));
}

fn weight_of(shape: &Shape, name: &str) -> f64 {
    let t = &model().macros;
    let i = t
        .names
        .iter()
        .position(|n| n == name)
        .unwrap_or_else(|| panic!("{name}"));
    t.weights(shape)
        .unwrap()
        .iter()
        .filter(|x| x.0 == i)
        .map(|x| x.1)
        .sum()
}

#[test]
fn macro_weights_of_data_md_general_example() {
    // g = 0.3, a = 0.6, muscle 0.5, weight 0.7, height 0.6 (DATA.md).
    let s = Shape {
        gender: 0.3,
        age: 0.6,
        weight: 0.7,
        height: 0.6,
        ..Shape::default()
    };
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(
        weight_of(&s, "macrodetails/african-female-young"),
        1.0 / 3.0 * 0.7 * 0.8
    ));
    assert!(close(
        weight_of(&s, "macrodetails/asian-male-old"),
        1.0 / 3.0 * 0.3 * 0.2
    ));
    assert!(close(
        weight_of(
            &s,
            "macrodetails/universal-male-old-averagemuscle-maxweight"
        ),
        0.3 * 0.2 * 0.4
    ));
    assert!(close(
        weight_of(
            &s,
            "macrodetails/height/female-young-averagemuscle-averageweight-maxheight"
        ),
        0.7 * 0.8 * 0.6 * 0.2
    ));
    assert_eq!(
        weight_of(
            &s,
            "macrodetails/height/female-young-averagemuscle-averageweight-minheight"
        ),
        0.0
    );
    // 12 race + 8 universal + 8 height targets; proportions and breast sit at 0.5.
    assert_eq!(model().macros.weights(&s).unwrap().len(), 28);
}

/// One vertex's offset in a `.target.gz`, read independently of the crate's parser.
fn offset_in(name: &str, vertex: usize) -> Vector3<f64> {
    let p = data_dir().join(format!("makehuman/targets/{name}.target.gz"));
    let mut text = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(p).unwrap())
        .read_to_string(&mut text)
        .unwrap();
    let mut d = Vector3::zeros();
    for l in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let f: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
        if f[0] as usize == vertex {
            d += Vector3::new(f[1], f[2], f[3]);
        }
    }
    d
}

#[test]
fn morph_of_one_vertex_by_hand() {
    // Female young, average everything, height 0.8: races 1/3 each, the empty universal target
    // and the maxheight target at 0.6.
    let s = Shape {
        gender: 0.0,
        height: 0.8,
        ..Shape::default()
    };
    let m = model().morph(&s).unwrap();
    for v in [5134usize, 0, 19150] {
        let mut want = model().mesh.positions[v];
        for r in ["african", "asian", "caucasian"] {
            want += offset_in(&format!("macrodetails/{r}-female-young"), v) / 3.0;
        }
        want += 0.6
            * offset_in(
                "macrodetails/height/female-young-averagemuscle-averageweight-maxheight",
                v,
            );
        assert!(
            (m[v] - want).norm() < 1e-5,
            "vertex {v}: {} vs {want}",
            m[v]
        );
    }
}

#[test]
fn heights_match_data_md() {
    let m = model();
    let bare = m.skin_height_dm(&m.mesh.positions);
    assert!((bare - 16.66).abs() < 0.005, "bare base mesh {bare} dm");
    let cm = |s: Shape| 10.0 * m.skin_height_dm(&m.morph(&s).unwrap());
    let female = cm(Shape {
        gender: 0.0,
        ..Shape::default()
    });
    let male = cm(Shape {
        gender: 1.0,
        ..Shape::default()
    });
    let old_male = cm(Shape {
        gender: 1.0,
        age: 1.0,
        ..Shape::default()
    });
    println!("bare {:.2} cm, default {:.2} cm, female {female:.2}, male {male:.2}, old male {old_male:.2}", 10.0 * bare, cm(Shape::default()));
    assert!((female - 159.0).abs() < 0.05, "{female}");
    assert!((male - 173.0).abs() < 0.05, "{male}");
    assert!((old_male - 170.0).abs() < 0.05, "{old_male}");
    // The height slider's ends for the young average female and male (DATA.md, whole cm).
    let f0 = cm(Shape {
        gender: 0.0,
        height: 0.0,
        ..Shape::default()
    });
    let m1 = cm(Shape {
        gender: 1.0,
        height: 1.0,
        ..Shape::default()
    });
    assert!(
        (f0 - 122.0).abs() < 0.6 && (m1 - 245.0).abs() < 0.6,
        "{f0} {m1}"
    );
}

#[test]
fn sampled_subjects_cover_150_to_200_cm() {
    let m = model();
    let mut s = SubjectSampler::new(7);
    let mut heights = Vec::new();
    for _ in 0..200 {
        let (shape, reported) = s.sample(m).unwrap();
        assert!(shape.validate().is_ok());
        // Measured on the full morph, over the skin vertices 0–13379 (DATA.md).
        let p = m.morph(&shape).unwrap();
        let ys = p[..13380].iter().map(|v| v.y);
        let h = 10.0 * (ys.clone().fold(f64::MIN, f64::max) - ys.fold(f64::MAX, f64::min));
        assert!((h - reported).abs() < 0.02, "{h} vs {reported}");
        assert!((149.98..=200.02).contains(&h), "{h}");
        heights.push(h);
    }
    heights.sort_by(f64::total_cmp);
    let (lo, hi) = (heights[0], heights[heights.len() - 1]);
    println!(
        "200 sampled heights: {lo:.2}–{hi:.2} cm, median {:.2}",
        heights[100]
    );
    assert!(lo < 152.0 && hi > 198.0, "{lo}–{hi}");
    // Every 10 cm band gets subjects.
    for band in 0..5 {
        let a = 150.0 + 10.0 * band as f64;
        assert!(
            heights.iter().filter(|&&h| h >= a && h < a + 10.0).count() >= 20,
            "band {a}"
        );
    }
    // Same seed, same subjects.
    let (a, _) = SubjectSampler::new(3).sample(m).unwrap();
    let (b, _) = SubjectSampler::new(3).sample(m).unwrap();
    assert_eq!(a, b);
}

#[test]
fn joints_match_mpfb2_default_positions() {
    // MPFB2's rig gives each bone end on MakeHuman's default human in metres, Z up, which
    // DATA.md says matches that human within 2 mm. Compare where both rigs use the same vertices.
    let m = model();
    let sub = m.subject(&Shape::default()).unwrap();
    let text =
        std::fs::read_to_string(data_dir().join("makehuman/rig/mpfb2/rig.default.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let (mut compared, mut worst) = (0, 0.0f64);
    for (name, bone) in json.as_object().unwrap() {
        let b = m.rig.bone(name).unwrap();
        for (end, joint) in [("head", m.rig.bones[b].head), ("tail", m.rig.bones[b].tail)] {
            let e = &bone[end];
            let verts: BTreeSet<u32> = match e["strategy"].as_str().unwrap() {
                "CUBE" => m
                    .mesh
                    .group_vertices(e["cube_name"].as_str().unwrap())
                    .into_iter()
                    .collect(),
                "VERTEX" => [e["vertex_index"].as_u64().unwrap() as u32].into(),
                "MEAN" => e["vertex_indices"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_u64().unwrap() as u32)
                    .collect(),
                s => panic!("{s}"),
            };
            let mine: BTreeSet<u32> = m.rig.joints[joint].vertices.iter().copied().collect();
            if verts != mine {
                continue;
            }
            let d = e["default_position"].as_array().unwrap();
            let want = Vector3::new(
                d[0].as_f64().unwrap(),
                d[1].as_f64().unwrap(),
                d[2].as_f64().unwrap(),
            );
            let p = sub.skeleton.joints[joint];
            let got = 0.1 * Vector3::new(p.x, -p.z, p.y);
            worst = worst.max((got - want).norm());
            compared += 1;
        }
    }
    println!(
        "{compared} bone ends compared, worst {:.2} mm",
        worst * 1000.0
    );
    assert!(compared >= 2 * 163 - 27, "{compared}");
    assert!(worst < 0.002, "{worst} m");
}

#[test]
fn rest_frames_follow_makehumans_rule() {
    let m = model();
    let sub = m
        .subject(&Shape {
            gender: 0.8,
            weight: 0.3,
            ..Shape::default()
        })
        .unwrap();
    for (i, b) in m.rig.bones.iter().enumerate() {
        let j = &sub.skeleton.joints;
        let r = sub.skeleton.frames[i].rotation.to_rotation_matrix();
        let (x, y, z) = (
            r.matrix().column(0).into_owned(),
            r.matrix().column(1).into_owned(),
            r.matrix().column(2).into_owned(),
        );
        let yw = (j[b.tail] - j[b.head]).normalize();
        assert!((y - yw).norm() < 1e-9, "{}", b.name);
        // X is the plane normal with its along-bone part removed (Y × (n × Y)).
        let [p1, p2, p3] = b.plane.map(|p| j[p]);
        let n = (p3 - p2)
            .normalize()
            .cross(&(p2 - p1).normalize())
            .normalize();
        let xw = (n - n.dot(&yw) * yw).normalize();
        assert!((x - xw).norm() < 1e-9, "{}", b.name);
        assert!((x.cross(&y) - z).norm() < 1e-9 && (r.matrix().determinant() - 1.0).abs() < 1e-9);
        assert!((sub.skeleton.frames[i].translation.vector - j[b.head]).norm() < 1e-12);
    }
}

#[test]
fn load_time_and_size() {
    let t = std::time::Instant::now();
    let m = egomocap_bodymodel::BodyModel::load(&data_dir()).unwrap();
    let load = t.elapsed();
    let t = std::time::Instant::now();
    let sub = m.subject(&Shape::default()).unwrap();
    let subject = t.elapsed();
    println!(
        "load {:.0} ms (this profile), model {:.1} MB on the heap, subject (morph + skeleton) {:.1} ms",
        load.as_secs_f64() * 1e3,
        m.heap_bytes() as f64 / 1e6,
        subject.as_secs_f64() * 1e3
    );
    assert_eq!(sub.vertices.len(), 19158);
    // A bound that catches an accidental blow-up (e.g. dense targets: 336 × 19158 × 12 B = 77 MB).
    assert!(m.heap_bytes() < 40_000_000, "{}", m.heap_bytes());
}

#[test]
fn missing_files_are_named() {
    let dir = tempdir();
    let e = egomocap_bodymodel::BodyModel::load(&dir)
        .unwrap_err()
        .to_string();
    assert!(e.contains("base.obj"), "{e}");
}

fn tempdir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("bodymodel-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}
