//! Every fixture written by Python's pickle, numpy and torch reads to the values the fixture
//! script recorded from the objects it pickled.

mod common;

use common::{enc, enc_tensor, expected, first_difference, fixture};
use egomocap_pickle::{torch, Dtype, ErrorKind, Value};
use serde_json::Value as Json;

#[test]
fn every_pickle_fixture_reads_to_the_tree_python_recorded() {
    let expected = expected();
    let pickles = expected["pickles"].as_object().expect("pickles");
    assert!(
        pickles.len() >= 15,
        "the script lists {} pickles",
        pickles.len()
    );
    for (file, tree) in pickles {
        let want = &expected["trees"][tree.as_str().expect("a tree name")];
        let value = egomocap_pickle::load(&fixture(file)).unwrap_or_else(|e| panic!("{e}"));
        if let Some(diff) = first_difference(want, &enc(&value), file) {
            panic!("{diff}");
        }
    }
}

#[test]
fn numpy_arrays_of_every_layout_read_in_c_order() {
    // A few values checked by hand against what numpy holds, beyond the tree comparison.
    for file in [
        "arrays_p2.pkl",
        "arrays_p4.pkl",
        "arrays_p5.pkl",
        "arrays_numpy1_p2.pkl",
    ] {
        let v = egomocap_pickle::load(&fixture(file)).unwrap();
        let array = |key: &str| match v.get(key) {
            Some(Value::Array(t)) => t.clone(),
            other => panic!("{file}: {key} is {other:?}"),
        };
        // np.asfortranarray(np.arange(12.).reshape(3, 4)): C order is 0..12 whatever the layout.
        let f = array("fortran_f64");
        assert_eq!(f.shape, vec![3, 4], "{file}");
        assert_eq!(
            f.to_f32(),
            (0..12).map(|i| i as f32).collect::<Vec<_>>(),
            "{file}"
        );
        // np.arange(6, dtype='>f4').reshape(2, 3) * 0.5
        let be = array("be_f32");
        assert_eq!(be.dtype(), Dtype::F32);
        assert_eq!(be.to_f32(), vec![0.0, 0.5, 1.0, 1.5, 2.0, 2.5], "{file}");
        let zero_d = array("zero_d");
        assert!(zero_d.shape.is_empty(), "{file}");
        assert_eq!(v.get("zero_d").and_then(Value::as_f64), Some(3.5));
        assert_eq!(array("empty").shape, vec![0, 3]);
        assert_eq!(
            v.get("scalar_i64").and_then(Value::as_i64),
            Some(-7),
            "{file}"
        );
        assert_eq!(
            v.get("scalar_u8").and_then(Value::as_i64),
            Some(200),
            "{file}"
        );
    }
}

#[test]
fn sceneego_labels_read_as_the_dataset_code_uses_them() {
    // local_pose_gt.pkl: a list of {ext_id, ego_pose_gt (15, 3) | None, calib_board_pose}.
    let v = egomocap_pickle::load(&fixture("sceneego_local_pose_gt.pkl")).unwrap();
    let frames = v.as_seq().expect("a list");
    let ids: Vec<_> = frames
        .iter()
        .map(|f| f.get("ext_id").and_then(Value::as_i64))
        .collect();
    assert_eq!(ids, vec![Some(1200), Some(1201), Some(1202)]);
    assert_eq!(frames[1].get("ego_pose_gt"), Some(&Value::None));
    match frames[0].get("ego_pose_gt") {
        Some(Value::Array(t)) => assert_eq!(
            (t.shape.as_slice(), t.dtype()),
            (&[15usize, 3][..], Dtype::F64)
        ),
        other => panic!("{other:?}"),
    }
}

fn tensor_list(file: &str) -> Vec<(String, Json)> {
    torch::load_state_dict(&fixture(file))
        .unwrap_or_else(|e| panic!("{e}"))
        .iter()
        .map(|(k, t)| (k.clone(), enc_tensor(t)))
        .collect()
}

#[test]
fn checkpoints_flatten_to_the_tensors_torch_saved() {
    let expected = expected();
    let archives = expected["torch"].as_object().expect("torch");
    assert!(archives.len() >= 3);
    for (file, want) in archives {
        let want: Vec<(String, Json)> = want
            .as_array()
            .expect("a list")
            .iter()
            .map(|pair| (pair[0].as_str().expect("a key").to_owned(), pair[1].clone()))
            .collect();
        let got = tensor_list(file);
        let keys = |v: &[(String, Json)]| v.iter().map(|(k, _)| k.clone()).collect::<Vec<_>>();
        assert_eq!(keys(&got), keys(&want), "{file}");
        for ((key, w), (_, g)) in want.iter().zip(&got) {
            if let Some(diff) = first_difference(w, g, &format!("{file}:{key}")) {
                panic!("{diff}");
            }
        }
    }
}

#[test]
fn checkpoint_views_keep_torch_strides_offsets_and_parameter_flags() {
    let expected = expected();
    let views = expected["torch_views"].as_object().expect("torch_views");
    let ckpt = torch::load(&fixture("state_dict.pth")).unwrap();
    let find = |key: &str| -> egomocap_pickle::TorchTensor {
        // Keys are dotted paths: the first part names the checkpoint entry, the rest (for the
        // state dict) one key of it.
        let (head, rest) = key.split_once('.').unwrap_or((key, ""));
        let entry = ckpt.get(head).unwrap_or_else(|| panic!("{head}"));
        let leaf = match entry {
            Value::Dict(_) => entry.get(rest).unwrap_or_else(|| panic!("{rest}")),
            Value::List(items) => &items[rest.parse::<usize>().unwrap()],
            other => other,
        };
        match leaf {
            Value::Tensor(t) => t.clone(),
            other => panic!("{key}: {other:?}"),
        }
    };
    assert!(views.len() > 20);
    for (key, want) in views {
        let t = find(key);
        let stride: Vec<usize> = want["stride"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(t.stride, stride, "{key}");
        assert_eq!(t.offset as u64, want["offset"].as_u64().unwrap(), "{key}");
        assert_eq!(
            t.requires_grad,
            want["requires_grad"].as_bool().unwrap(),
            "{key}"
        );
        assert_eq!(t.parameter, want["parameter"].as_bool().unwrap(), "{key}");
    }
    // The fixture really has the cases it is meant to: a transposed view and a parameter.
    assert_eq!(find("state_dict.extra.transposed").stride, vec![1, 10]);
    assert!(find("param").parameter);
}

#[test]
fn the_legacy_format_is_named_as_out_of_scope() {
    let path = fixture("legacy.pth");
    let err = torch::load(&path).unwrap_err();
    assert_eq!(err.kind, ErrorKind::LegacyTorch);
    let text = err.to_string();
    assert!(
        text.contains("legacy.pth") && text.contains("legacy"),
        "{text}"
    );
}

#[test]
fn a_cyclic_pickle_is_refused() {
    let err = egomocap_pickle::load(&fixture("cyclic.pkl")).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::Cyclic(_)), "{err}");
}
