//! Weight averaging: the element-wise mean of several safetensors files of one network, e.g. the
//! checkpoints of a run's last steps (stochastic weight averaging, Izmailov et al. 2018). The
//! mean of weights a few hundred small steps apart sits nearer the middle of the basin the
//! optimiser wanders in than any one of them.
//!
//! Works on the files alone, so it serves every network egomocap trains (body, hands, prior).
//! BatchNorm's running statistics are averaged like every other tensor rather than measured
//! again on data: an approximation that holds for checkpoints close together.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use safetensors::{Dtype, SafeTensors};

/// Why averaging failed; every message names the file and, where it applies, the tensor.
#[derive(Debug, thiserror::Error)]
pub enum AverageError {
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("{path}: not a safetensors file: {message}")]
    Format { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Mismatch { path: PathBuf, message: String },
    #[error("average needs at least one weights file")]
    Empty,
}

/// Reads `inputs` (safetensors, all with the same tensor names, shapes and float32 data) and
/// writes their element-wise mean to `out` (temp file + rename). The first file's metadata is
/// kept, with `averaged_from` = the number of files. Returns the number of tensors written.
pub fn average_weights(inputs: &[PathBuf], out: &Path) -> Result<usize, AverageError> {
    let first = inputs.first().ok_or(AverageError::Empty)?;
    let io = |p: &Path, e: std::io::Error| AverageError::Io {
        path: p.to_path_buf(),
        message: e.to_string(),
    };
    let read = |p: &Path| std::fs::read(p).map_err(|e| io(p, e));
    let format = |p: &Path, e: safetensors::SafeTensorError| AverageError::Format {
        path: p.to_path_buf(),
        message: e.to_string(),
    };
    let bytes = read(first)?;
    let (_, meta) = SafeTensors::read_metadata(&bytes).map_err(|e| format(first, e))?;
    let reference = SafeTensors::deserialize(&bytes).map_err(|e| format(first, e))?;
    // Name -> (shape, running sum in f64 so that the mean does not depend on the file order
    // beyond rounding far below f32's resolution).
    let mut sums: BTreeMap<String, (Vec<usize>, Vec<f64>)> = BTreeMap::new();
    for (name, view) in reference.tensors() {
        check_f32(first, &name, view.dtype())?;
        let mut sum = vec![0.0f64; view.data().len() / 4];
        add(&mut sum, view.data());
        sums.insert(name, (view.shape().to_vec(), sum));
    }
    for path in &inputs[1..] {
        let bytes = read(path)?;
        let file = SafeTensors::deserialize(&bytes).map_err(|e| format(path, e))?;
        let mismatch = |message: String| AverageError::Mismatch {
            path: path.clone(),
            message,
        };
        if let Some(extra) = file.names().into_iter().find(|n| !sums.contains_key(*n)) {
            return Err(mismatch(format!(
                "has tensor {extra}, which {} lacks",
                first.display()
            )));
        }
        for (name, (shape, sum)) in sums.iter_mut() {
            let view = file.tensor(name).map_err(|_| {
                mismatch(format!(
                    "lacks tensor {name}, which {} has",
                    first.display()
                ))
            })?;
            check_f32(path, name, view.dtype())?;
            if view.shape() != shape.as_slice() {
                return Err(mismatch(format!(
                    "tensor {name} has shape {:?}, {} has {shape:?}",
                    view.shape(),
                    first.display()
                )));
            }
            add(sum, view.data());
        }
    }
    let n = inputs.len() as f64;
    let means: Vec<(String, Vec<usize>, Vec<u8>)> = sums
        .into_iter()
        .map(|(name, (shape, sum))| {
            let data = sum
                .iter()
                .flat_map(|s| ((s / n) as f32).to_le_bytes())
                .collect();
            (name, shape, data)
        })
        .collect();
    let views = means
        .iter()
        .map(|(name, shape, data)| {
            let view = safetensors::tensor::TensorView::new(Dtype::F32, shape.clone(), data)
                .expect("a float32 buffer of the shape's size");
            (name.as_str(), view)
        })
        .collect::<Vec<_>>();
    let mut info: HashMap<String, String> = meta.metadata().clone().unwrap_or_default();
    info.insert("averaged_from".into(), inputs.len().to_string());
    let serialized =
        safetensors::serialize(views, Some(info)).map_err(|e| AverageError::Format {
            path: out.to_path_buf(),
            message: e.to_string(),
        })?;
    let tmp = out.with_extension("safetensors.tmp");
    std::fs::write(&tmp, serialized).map_err(|e| io(&tmp, e))?;
    std::fs::rename(&tmp, out).map_err(|e| io(out, e))?;
    Ok(means.len())
}

fn check_f32(path: &Path, name: &str, dtype: Dtype) -> Result<(), AverageError> {
    if dtype == Dtype::F32 {
        Ok(())
    } else {
        Err(AverageError::Mismatch {
            path: path.to_path_buf(),
            message: format!("tensor {name} is {dtype:?}; only float32 weights can be averaged"),
        })
    }
}

fn add(sum: &mut [f64], data: &[u8]) {
    for (s, b) in sum.iter_mut().zip(data.chunks_exact(4)) {
        *s += f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use safetensors::tensor::TensorView;

    /// A tensor to write: name, shape, values.
    type Named<'a> = (&'a str, Vec<usize>, Vec<f32>);
    /// A file read back: name -> (shape, values).
    type Tensors = HashMap<String, (Vec<usize>, Vec<f32>)>;

    fn write(path: &Path, tensors: &[Named], dtype: Dtype) {
        let bytes: Vec<Vec<u8>> = tensors
            .iter()
            .map(|(_, _, v)| v.iter().flat_map(|x| x.to_le_bytes()).collect())
            .collect();
        // Any other dtype reuses the float bytes (int32 is also 4 bytes wide).
        let views = tensors
            .iter()
            .zip(&bytes)
            .map(|((n, s, _), b)| (*n, TensorView::new(dtype, s.clone(), b).unwrap()));
        let meta = HashMap::from([("producer".to_string(), "test".to_string())]);
        std::fs::write(path, safetensors::serialize(views, Some(meta)).unwrap()).unwrap();
    }

    fn read(path: &Path) -> (Tensors, HashMap<String, String>) {
        let bytes = std::fs::read(path).unwrap();
        let (_, meta) = SafeTensors::read_metadata(&bytes).unwrap();
        let file = SafeTensors::deserialize(&bytes).unwrap();
        let tensors = file
            .tensors()
            .into_iter()
            .map(|(n, v)| {
                let values = v
                    .data()
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect();
                (n, (v.shape().to_vec(), values))
            })
            .collect();
        (tensors, meta.metadata().clone().unwrap())
    }

    #[test]
    fn the_average_is_the_element_wise_mean_of_every_tensor() {
        let dir = tempfile::tempdir().unwrap();
        let paths: Vec<PathBuf> = (0..3)
            .map(|i| dir.path().join(format!("w{i}.safetensors")))
            .collect();
        write(
            &paths[0],
            &[
                ("a.weight", vec![2, 2], vec![1.0, 2.0, 3.0, 4.0]),
                ("b", vec![1], vec![-3.0]),
            ],
            Dtype::F32,
        );
        write(
            &paths[1],
            &[
                ("a.weight", vec![2, 2], vec![3.0, 2.0, 0.0, 4.0]),
                ("b", vec![1], vec![0.5]),
            ],
            Dtype::F32,
        );
        write(
            &paths[2],
            &[
                ("b", vec![1], vec![1.0]),
                ("a.weight", vec![2, 2], vec![2.0, 5.0, 0.0, -8.0]),
            ],
            Dtype::F32,
        );
        let out = dir.path().join("mean.safetensors");
        assert_eq!(average_weights(&paths, &out).unwrap(), 2);
        let (tensors, meta) = read(&out);
        // Means worked out by hand.
        assert_eq!(tensors["a.weight"], (vec![2, 2], vec![2.0, 3.0, 1.0, 0.0]));
        assert_eq!(tensors["b"], (vec![1], vec![-0.5]));
        assert_eq!(meta["producer"], "test");
        assert_eq!(meta["averaged_from"], "3");
        assert!(!dir.path().join("mean.safetensors.tmp").exists());
    }

    #[test]
    fn files_of_different_networks_are_refused_naming_the_file_and_tensor() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.safetensors");
        write(&a, &[("x", vec![2], vec![1.0, 2.0])], Dtype::F32);
        let out = dir.path().join("out.safetensors");
        let cases: [(&str, &[Named], Dtype, &str); 4] = [
            (
                "shape",
                &[("x", vec![1, 2], vec![1.0, 2.0])],
                Dtype::F32,
                "shape [1, 2]",
            ),
            (
                "extra",
                &[("x", vec![2], vec![1.0, 2.0]), ("y", vec![1], vec![0.0])],
                Dtype::F32,
                "has tensor y",
            ),
            (
                "missing",
                &[("z", vec![2], vec![1.0, 2.0])],
                Dtype::F32,
                "has tensor z",
            ),
            (
                "dtype",
                &[("x", vec![2], vec![1.0, 2.0])],
                Dtype::I32,
                "x is I32",
            ),
        ];
        for (what, tensors, dtype, expect) in cases {
            let b = dir.path().join(format!("{what}.safetensors"));
            write(&b, tensors, dtype);
            let e = average_weights(&[a.clone(), b.clone()], &out)
                .expect_err(what)
                .to_string();
            assert!(e.contains(&format!("{what}.safetensors")), "{what}: {e}");
            assert!(e.contains(expect), "{what}: {e}");
            assert!(!out.exists(), "{what}: nothing written");
        }
        let b = dir.path().join("fewer.safetensors");
        write(&b, &[], Dtype::F32);
        let e = average_weights(&[a.clone(), b], &out)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fewer.safetensors") && e.contains("lacks tensor x"),
            "{e}"
        );
        let e = average_weights(&[a, dir.path().join("none.safetensors")], &out)
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.safetensors"), "{e}");
        assert!(matches!(
            average_weights(&[], &out),
            Err(AverageError::Empty)
        ));
    }

    #[test]
    fn averaged_body_weights_load_into_the_network_and_hold_the_mean() {
        use crate::train::{load_weights, save_weights};
        use crate::{BodyNet, BodyNetConfig};
        use burn::tensor::Device;
        let dir = tempfile::tempdir().unwrap();
        let config = BodyNetConfig::preset("tiny").unwrap();
        let device = Device::flex();
        let paths: Vec<PathBuf> = ["a", "b"]
            .iter()
            .map(|n| dir.path().join(format!("{n}.safetensors")))
            .collect();
        for p in &paths {
            save_weights(&BodyNet::new(&config, &device), p).unwrap();
        }
        let out = dir.path().join("mean.safetensors");
        average_weights(&paths, &out).unwrap();
        let net = load_weights(&config, &out, &device).unwrap();
        let again = dir.path().join("again.safetensors");
        save_weights(&net, &again).unwrap();
        let (a, _) = read(&paths[0]);
        let (b, _) = read(&paths[1]);
        let (m, _) = read(&again);
        assert_eq!(m.len(), a.len());
        let mut differ = 0;
        for (name, (shape, values)) in &m {
            assert_eq!(shape, &a[name].0, "{name}");
            for ((x, y), v) in a[name].1.iter().zip(&b[name].1).zip(values) {
                let mean = (x + y) / 2.0;
                assert!(
                    (v - mean).abs() <= 1e-6 * mean.abs().max(1.0),
                    "{name}: {v} vs {mean}"
                );
                differ += usize::from(x != y);
            }
        }
        assert!(
            differ > 1000,
            "two random networks differ ({differ} values)"
        );
    }
}
