//! Malformed streams and archives are errors that say where, never panics.

mod common;

use common::{expected, fixture};
use egomocap_pickle::{from_slice, torch, Error, ErrorKind};

fn err(bytes: &[u8]) -> Error {
    match from_slice(bytes) {
        Ok(v) => panic!("{bytes:?} read as {v:?}"),
        Err(e) => e,
    }
}

#[test]
fn every_truncation_of_a_pickle_is_a_truncation_error_at_or_before_the_cut() {
    for file in [
        "basic_p2.pkl",
        "basic_p4.pkl",
        "basic_p5.pkl",
        "arrays_p3.pkl",
        "arrays_p5.pkl",
        "sceneego_local_pose_gt.pkl",
        "egowholebody_labels_new.pkl",
    ] {
        let bytes = std::fs::read(fixture(file)).unwrap();
        assert!(from_slice(&bytes).is_ok(), "{file} whole");
        for cut in 0..bytes.len() {
            let e = err(&bytes[..cut]);
            // Every opcode before the cut is the fixture's own, so the only possible fault is
            // the missing rest: a payload cut short, or no STOP.
            assert!(
                matches!(e.kind, ErrorKind::Truncated { .. } | ErrorKind::NoStop),
                "{file} cut at {cut}: {e}"
            );
            let offset = e.offset.expect("an offset");
            assert!(offset <= cut as u64, "{file} cut at {cut}: {e}");
        }
    }
}

#[test]
fn every_truncation_of_a_checkpoint_is_an_error() {
    let bytes = std::fs::read(fixture("state_dict.pth")).unwrap();
    assert!(torch::from_slice(&bytes).is_ok());
    for cut in 0..bytes.len() {
        assert!(torch::from_slice(&bytes[..cut]).is_err(), "cut at {cut}");
    }
}

#[test]
fn an_unknown_opcode_is_named_with_its_offset() {
    for code in [0xffu8, 0x99, b'z', 0x00] {
        let e = err(&[0x80, 0x04, code, b'.']);
        assert_eq!(
            e,
            Error {
                path: None,
                entry: None,
                offset: Some(2),
                kind: ErrorKind::UnknownOpcode(code)
            }
        );
    }
    assert_eq!(
        err(b"\x80\x04K\x01\xff").to_string(),
        "byte 4: unknown opcode 0xff"
    );
}

#[test]
fn a_memo_index_never_stored_is_an_error() {
    assert_eq!(err(b"\x80\x02h\x05.").kind, ErrorKind::MemoMissing(5));
    assert_eq!(err(b"\x80\x02h\x05.").offset, Some(2));
    assert_eq!(
        err(b"\x80\x04]\x94j\x00\x00\x01\x00.").kind,
        ErrorKind::MemoMissing(65536)
    );
    assert_eq!(err(b"\x80\x04]\x94j\x00\x00\x01\x00.").offset, Some(4));
    // Index 0 exists (MEMOIZE), index 1 does not.
    assert_eq!(err(b"\x80\x04]\x94h\x01.").kind, ErrorKind::MemoMissing(1));
    // Protocol 0's text form.
    assert_eq!(err(b"(lp0\ng7\n.").kind, ErrorKind::MemoMissing(7));
}

#[test]
fn stack_underflow_is_an_error_at_the_opcode() {
    let cases: [(&[u8], &str, u64); 8] = [
        (b"\x80\x02.", "STOP", 2),
        (b"\x80\x02K\x01\x86.", "TUPLE2", 4),
        (b"\x80\x02(K\x01s.", "SETITEM", 5),
        (b"\x80\x02]a.", "APPEND", 3),
        (b"\x80\x02R.", "REDUCE", 2),
        (b"\x80\x02Nb.", "BUILD", 3),
        (b"\x80\x04)\x93.", "STACK_GLOBAL", 3),
        // A MARK hides what is below it: TUPLE1 may not reach past it.
        (b"\x80\x02K\x01(\x85.", "TUPLE1", 5),
    ];
    for (bytes, opcode, offset) in cases {
        let e = err(bytes);
        assert_eq!(
            (e.kind.clone(), e.offset),
            (ErrorKind::StackUnderflow { opcode }, Some(offset)),
            "{bytes:?}: {e}"
        );
    }
    assert_eq!(
        err(b"\x80\x02t.").kind,
        ErrorKind::NoMark { opcode: "TUPLE" }
    );
    assert_eq!(
        err(b"\x80\x02]e.").kind,
        ErrorKind::NoMark { opcode: "APPENDS" }
    );
}

#[test]
fn declared_lengths_beyond_the_data_are_truncation_errors() {
    let huge = 1u64 << 40;
    let cases: Vec<(Vec<u8>, &str, u64)> = vec![
        (
            [&[b'X'][..], &0xffff_fff0u32.to_le_bytes()].concat(),
            "BINUNICODE",
            0xffff_fff0,
        ),
        (
            [&[b'B'][..], &0xffff_fff0u32.to_le_bytes()].concat(),
            "BINBYTES",
            0xffff_fff0,
        ),
        (
            [&[0x8d][..], &huge.to_le_bytes()].concat(),
            "BINUNICODE8",
            huge,
        ),
        (
            [&[0x8e][..], &huge.to_le_bytes()].concat(),
            "BINBYTES8",
            huge,
        ),
        (
            [&[0x96][..], &u64::MAX.to_le_bytes()].concat(),
            "BYTEARRAY8",
            u64::MAX,
        ),
        ([&[0x95][..], &huge.to_le_bytes()].concat(), "FRAME", huge),
        (
            [&[0x8b][..], &0x7fff_ffffi32.to_le_bytes()].concat(),
            "LONG4",
            0x7fff_ffff,
        ),
        (
            [&[b'T'][..], &0x7fff_ffffi32.to_le_bytes()].concat(),
            "BINSTRING",
            0x7fff_ffff,
        ),
        (vec![b'C', 200], "SHORT_BINBYTES", 200),
        (vec![0x8c, 200], "SHORT_BINUNICODE", 200),
    ];
    for (op, what, needed) in cases {
        let bytes = [&b"\x80\x04"[..], &op, b"abc"].concat();
        let e = err(&bytes);
        assert_eq!(
            e.kind,
            ErrorKind::Truncated {
                what,
                needed,
                available: 3
            },
            "{what}"
        );
        assert_eq!(e.offset, Some(2), "{what}");
    }
    let negative = [&b"\x80\x02T"[..], &(-5i32).to_le_bytes(), b"abc"].concat();
    assert!(matches!(err(&negative).kind, ErrorKind::Malformed(_)));
}

#[test]
fn numpy_arrays_whose_bytes_do_not_match_shape_and_dtype_are_errors_at_their_call() {
    let expected = expected();
    let offsets = &expected["array_error_offsets"];
    let e = egomocap_pickle::load(&fixture("bad_array_bytes.pkl")).unwrap_err();
    assert_eq!(
        e.kind,
        ErrorKind::ArrayBytes {
            shape: vec![2, 2],
            dtype: "float64",
            expected: 32,
            actual: 31
        }
    );
    assert_eq!(e.offset, offsets["bad_array_bytes.pkl"].as_u64());
    assert!(
        e.to_string().starts_with(&format!(
            "{}: byte ",
            fixture("bad_array_bytes.pkl").display()
        )),
        "{e}"
    );

    let e = egomocap_pickle::load(&fixture("bad_array_huge_shape.pkl")).unwrap_err();
    assert_eq!(
        e.kind,
        ErrorKind::ArrayBytes {
            shape: vec![1 << 40, 1 << 40],
            dtype: "float64",
            expected: u64::MAX,
            actual: 8
        }
    );
    assert_eq!(e.offset, offsets["bad_array_huge_shape.pkl"].as_u64());
}

#[test]
fn operands_of_the_wrong_kind_are_errors() {
    let e = err(b"\x80\x02)K\x01a.");
    assert_eq!(
        e.kind,
        ErrorKind::WrongType {
            opcode: "APPEND",
            expected: "a list",
            found: "tuple"
        }
    );
    assert_eq!(e.offset, Some(5));
    assert_eq!(
        err(b"\x80\x02]Nb.").kind,
        ErrorKind::WrongType {
            opcode: "BUILD",
            expected: "an object",
            found: "list"
        }
    );
    assert_eq!(
        err(b"\x80\x04K\x01K\x02\x93.").kind,
        ErrorKind::WrongType {
            opcode: "STACK_GLOBAL",
            expected: "a str",
            found: "int"
        }
    );
    // REDUCE's arguments are checked when the tree is built; the error names the REDUCE.
    let e = err(b"\x80\x02cfoo\nbar\nK\x01R.");
    assert_eq!(
        e.kind,
        ErrorKind::WrongType {
            opcode: "REDUCE",
            expected: "an argument tuple",
            found: "int"
        }
    );
    assert_eq!(e.offset, Some(13));
    assert!(
        matches!(err(b"\x80\x02(K\x01d.").kind, ErrorKind::Malformed(_)),
        "odd DICT"
    );
    assert_eq!(err(b"\x80\x06N.").kind, ErrorKind::UnsupportedProtocol(6));
}

#[test]
fn a_stream_without_stop_is_an_error_at_its_end() {
    let e = err(b"\x80\x02N");
    assert_eq!((e.kind, e.offset), (ErrorKind::NoStop, Some(3)));
    assert_eq!(err(b"").kind, ErrorKind::NoStop);
}

#[test]
fn nesting_deeper_than_the_limit_is_refused() {
    // 300 empty lists, each APPENDed into the one below: a list nested 300 deep.
    let mut bytes = b"\x80\x02".to_vec();
    bytes.extend(std::iter::repeat_n(b']', 300));
    bytes.extend(std::iter::repeat_n(b'a', 299));
    bytes.push(b'.');
    assert!(matches!(err(&bytes).kind, ErrorKind::TooDeep(_)));
    // 100 deep is fine.
    let mut ok = b"\x80\x02".to_vec();
    ok.extend(std::iter::repeat_n(b']', 100));
    ok.extend(std::iter::repeat_n(b'a', 99));
    ok.push(b'.');
    assert!(from_slice(&ok).is_ok());
}

#[test]
fn memo_sharing_that_would_grow_exponentially_is_refused() {
    // t0 = []; t(k+1) = (tk, tk): 60 doublings in 300 bytes, 2^60 copies once built.
    let mut bytes = b"\x80\x02]q\x00".to_vec();
    for _ in 0..60 {
        bytes.extend(b"h\x00h\x00\x86q\x00");
    }
    bytes.push(b'.');
    assert!(
        matches!(err(&bytes).kind, ErrorKind::TooLarge { .. }),
        "{}",
        err(&bytes)
    );
    // A little sharing is fine: 2^10 copies of an empty list.
    let mut ok = b"\x80\x02]q\x00".to_vec();
    for _ in 0..10 {
        ok.extend(b"h\x00h\x00\x86q\x00");
    }
    ok.push(b'.');
    assert!(from_slice(&ok).is_ok());
}

#[test]
fn inconsistent_checkpoints_are_errors_naming_file_record_and_offset() {
    let load = |name: &str| torch::load(&fixture(name)).unwrap_err();
    let e = load("bad_storage_short.pth");
    assert_eq!(
        e.kind,
        ErrorKind::StorageTooShort {
            key: "0".into(),
            needed: 4000,
            actual: 16
        }
    );
    assert_eq!(e.entry.as_deref(), Some("archive/data.pkl"));
    assert!(e.offset.is_some());
    let text = e.to_string();
    assert!(
        text.starts_with(&format!(
            "{}: `archive/data.pkl`: byte ",
            fixture("bad_storage_short.pth").display()
        )),
        "{text}"
    );

    assert_eq!(
        load("bad_numel_huge.pth").kind,
        ErrorKind::StorageTooShort {
            key: "0".into(),
            needed: 1 << 62,
            actual: 16
        }
    );
    assert_eq!(
        load("bad_view_out_of_bounds.pth").kind,
        ErrorKind::TensorOutOfBounds {
            view: "size [3, 2], stride [2, 1], offset 0".into(),
            needed: 5,
            numel: 4
        }
    );
    assert!(matches!(
        load("bad_view_expanded.pth").kind,
        ErrorKind::TooLarge { .. }
    ));
    assert_eq!(
        load("bad_missing_record.pth").kind,
        ErrorKind::MissingRecord("archive/data/7".into())
    );
    assert!(matches!(
        load("bad_no_data_pkl.pth").kind,
        ErrorKind::NotACheckpoint(_)
    ));

    // An unknown storage type is no error when reading, only when asked for as a tensor.
    let value = torch::load(&fixture("bad_unknown_storage.pth")).unwrap();
    let e = torch::flatten_tensors(&value).unwrap_err();
    assert_eq!(
        e.kind,
        ErrorKind::UnsupportedTensor {
            key: "w".into(),
            class: "torch._utils._rebuild_tensor_v2".into()
        }
    );
}

#[test]
fn files_that_are_no_checkpoint_say_so() {
    assert!(matches!(
        torch::from_slice(b"hello").unwrap_err().kind,
        ErrorKind::NotACheckpoint(_)
    ));
    assert!(matches!(
        torch::from_slice(b"").unwrap_err().kind,
        ErrorKind::NotACheckpoint(_)
    ));
    assert!(matches!(
        torch::from_slice(b"PK\x03\x04garbage").unwrap_err().kind,
        ErrorKind::Zip(_)
    ));
    let missing = fixture("no-such-file.pth");
    let e = torch::load(&missing).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Io(_)) && e.path.as_deref() == Some(missing.as_path()));
}
