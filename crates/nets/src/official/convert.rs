//! Tensors of PyTorch modules into burn's: layouts and names (docs/official-checkpoints.md §3).

use burn::module::{Param, RunningState};
use burn::nn::{BatchNorm, LayerNorm, Linear};
use burn::tensor::{Device, Tensor, TensorData};

use super::{OfficialError, StateDict};

/// The `num_heads` the checkpoint's `meta.config` names, if any: mmcv keeps the training
/// config's text there (`num_heads=12`), and the parity fixtures a JSON (`"num_heads": 2`).
pub(super) fn meta_num_heads(sd: &StateDict) -> Option<usize> {
    let text = sd.meta.as_ref()?.get("config")?.as_str()?;
    let at = text.find("num_heads")? + "num_heads".len();
    let rest = text[at..].trim_start_matches(|c: char| {
        c == '"' || c == '\'' || c == ':' || c == '=' || c.is_whitespace()
    });
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().ok().filter(|&h| h > 0)
}

/// A row-major `rows × cols` matrix transposed.
pub(super) fn transpose(w: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; w.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = w[r * cols + c];
        }
    }
    out
}

/// A PyTorch `Linear` (`weight` (out, in), `bias` (out)) into burn's (`[in, out]`).
pub(super) fn set_linear(
    l: &mut Linear,
    sd: &mut StateDict,
    prefix: &str,
    d_in: usize,
    d_out: usize,
    device: &Device,
) -> Result<(), OfficialError> {
    let w = sd.take(&format!("{prefix}.weight"), &[d_out, d_in])?;
    let b = sd.take(&format!("{prefix}.bias"), &[d_out])?;
    l.weight = Param::from_tensor(Tensor::from_data(
        TensorData::new(transpose(&w, d_out, d_in), [d_in, d_out]),
        device,
    ));
    l.bias = Some(Param::from_tensor(Tensor::from_data(
        TensorData::new(b, [d_out]),
        device,
    )));
    Ok(())
}

/// A tensor of `shape` from row-major `v` (of the shape's length).
pub(super) fn tensor<const D: usize>(v: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

pub(super) fn vector(v: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

/// A LayerNorm's `weight`, `bias` into `gamma`, `beta` (ε stays egomocap's 1e-6, the official's).
pub(super) fn set_layer_norm(
    ln: &mut LayerNorm,
    sd: &mut StateDict,
    prefix: &str,
    d: usize,
    device: &Device,
) -> Result<(), OfficialError> {
    ln.gamma = Param::from_tensor(vector(sd.take(&format!("{prefix}.weight"), &[d])?, device));
    ln.beta = Some(Param::from_tensor(vector(
        sd.take(&format!("{prefix}.bias"), &[d])?,
        device,
    )));
    Ok(())
}

/// A BatchNorm2d's `weight`, `bias`, `running_mean`, `running_var` (ε 1e-5 in both).
pub(super) fn set_batch_norm(
    bn: &mut BatchNorm,
    sd: &mut StateDict,
    prefix: &str,
    d: usize,
    device: &Device,
) -> Result<(), OfficialError> {
    bn.gamma = Param::from_tensor(vector(sd.take(&format!("{prefix}.weight"), &[d])?, device));
    bn.beta = Param::from_tensor(vector(sd.take(&format!("{prefix}.bias"), &[d])?, device));
    bn.running_mean = RunningState::new(vector(
        sd.take(&format!("{prefix}.running_mean"), &[d])?,
        device,
    ));
    bn.running_var = RunningState::new(vector(
        sd.take(&format!("{prefix}.running_var"), &[d])?,
        device,
    ));
    Ok(())
}
