//! Which device the networks run on: burn's Flex backend on the CPU unless the program chose a
//! GPU (`egomocap --device cuda`) before building its first network.
//!
//! burn 0.22 dispatches at run time, so one build can hold several backends; the GPU ones are
//! cargo features of this crate (`cuda`, `wgpu`) that CI does not build (README, "GPUs").
//! Everything that loads or trains a network asks [`device`] for its device, so the choice is
//! made once, at the top of the program, and not threaded through every constructor.

use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

use burn::tensor::{Device, Tensor, TensorData};

/// A device the networks can run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ComputeDevice {
    /// burn's Flex backend on the CPU (always built; the default).
    #[default]
    Cpu,
    /// A CUDA GPU by index (the `cuda` feature).
    Cuda(usize),
    /// The GPU `wgpu` picks: Vulkan, Metal or DirectX 12 (the `wgpu` feature).
    Wgpu,
}

/// Why a device cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ComputeError {
    #[error("unknown device {0:?}: expected cpu, cuda, cuda:N (a GPU index) or wgpu")]
    Unknown(String),
    #[error(
        "this egomocap was built without the `{feature}` feature, so it cannot run on {device}; \
         build it with `cargo build --release -p egomocap --features {feature}` (README, \"GPUs\")"
    )]
    NotBuilt {
        device: ComputeDevice,
        feature: &'static str,
    },
    #[error("{device} did not run a test computation: {message}")]
    Broken {
        device: ComputeDevice,
        message: String,
    },
    #[error("the device is already chosen ({0}); choose it once, before any network is built")]
    AlreadyChosen(ComputeDevice),
}

impl fmt::Display for ComputeDevice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ComputeDevice::Cpu => write!(f, "cpu"),
            ComputeDevice::Cuda(i) => write!(f, "cuda:{i}"),
            ComputeDevice::Wgpu => write!(f, "wgpu"),
        }
    }
}

impl FromStr for ComputeDevice {
    type Err = ComputeError;

    /// `cpu`, `cuda` (GPU 0), `cuda:N` or `wgpu`, in any case.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let lower = text.trim().to_ascii_lowercase();
        match lower.as_str() {
            "cpu" | "flex" => Ok(ComputeDevice::Cpu),
            "cuda" => Ok(ComputeDevice::Cuda(0)),
            "wgpu" => Ok(ComputeDevice::Wgpu),
            _ => lower
                .strip_prefix("cuda:")
                .and_then(|i| i.parse().ok())
                .map(ComputeDevice::Cuda)
                .ok_or_else(|| ComputeError::Unknown(text.to_string())),
        }
    }
}

impl ComputeDevice {
    /// The devices this build can run on, as [`FromStr`] spells them.
    pub fn built() -> Vec<&'static str> {
        let mut names = vec!["cpu"];
        if cfg!(feature = "cuda") {
            names.push("cuda[:N]");
        }
        if cfg!(feature = "wgpu") {
            names.push("wgpu");
        }
        names
    }

    /// burn's device for it, or why this build has none. Lazy, as burn's constructors are:
    /// [`select`] is what tries it.
    pub fn burn_device(self) -> Result<Device, ComputeError> {
        match self {
            ComputeDevice::Cpu => Ok(Device::flex()),
            ComputeDevice::Cuda(index) => cuda(index).ok_or(ComputeError::NotBuilt {
                device: self,
                feature: "cuda",
            }),
            ComputeDevice::Wgpu => wgpu().ok_or(ComputeError::NotBuilt {
                device: self,
                feature: "wgpu",
            }),
        }
    }
}

#[cfg(feature = "cuda")]
fn cuda(index: usize) -> Option<Device> {
    Some(Device::cuda(index))
}

#[cfg(not(feature = "cuda"))]
fn cuda(_index: usize) -> Option<Device> {
    None
}

#[cfg(feature = "wgpu")]
fn wgpu() -> Option<Device> {
    Some(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice))
}

#[cfg(not(feature = "wgpu"))]
fn wgpu() -> Option<Device> {
    None
}

static CHOSEN: OnceLock<(ComputeDevice, Device)> = OnceLock::new();

/// Makes `choice` the device of every network built from now on, after checking that a GPU
/// runs a small computation (a GPU backend that cannot start panics inside burn; that panic
/// becomes [`ComputeError::Broken`] here instead of a crash halfway through a job). Only once
/// per process, before the first [`device`] call; choosing the same device again is allowed.
pub fn select(choice: ComputeDevice) -> Result<(), ComputeError> {
    if let Some((chosen, _)) = CHOSEN.get() {
        return if *chosen == choice {
            Ok(())
        } else {
            Err(ComputeError::AlreadyChosen(*chosen))
        };
    }
    let device = choice.burn_device()?;
    if choice == ComputeDevice::Cpu {
        // Flex is plain Rust on this CPU: nothing to start, nothing to try (every command
        // passes here at start-up).
        return CHOSEN
            .set((choice, device))
            .map_err(|_| ComputeError::AlreadyChosen(chosen()));
    }
    let probe = device.clone();
    let sum = std::panic::catch_unwind(move || {
        let t = Tensor::<1>::from_data(TensorData::new(vec![1.0f32, 2.0, 3.0], [3]), &probe);
        t.sum().into_scalar::<f32>()
    });
    match sum {
        Ok(6.0) => {}
        Ok(s) => {
            return Err(ComputeError::Broken {
                device: choice,
                message: format!("1 + 2 + 3 came out as {s}"),
            })
        }
        Err(panic) => {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "the backend panicked".into());
            return Err(ComputeError::Broken {
                device: choice,
                message,
            });
        }
    }
    CHOSEN
        .set((choice, device))
        .map_err(|_| ComputeError::AlreadyChosen(CHOSEN.get().expect("set").0))
}

/// The device networks are built on: the one [`select`] chose, else Flex on the CPU (which
/// then stays the choice).
pub fn device() -> Device {
    CHOSEN
        .get_or_init(|| (ComputeDevice::Cpu, Device::flex()))
        .1
        .clone()
}

/// Which device [`device`] gives.
pub fn chosen() -> ComputeDevice {
    CHOSEN.get().map(|(c, _)| *c).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_print_back() {
        for (text, want) in [
            ("cpu", ComputeDevice::Cpu),
            ("CPU", ComputeDevice::Cpu),
            ("flex", ComputeDevice::Cpu),
            ("cuda", ComputeDevice::Cuda(0)),
            ("cuda:3", ComputeDevice::Cuda(3)),
            (" wgpu ", ComputeDevice::Wgpu),
        ] {
            let got: ComputeDevice = text.parse().unwrap();
            assert_eq!(got, want, "{text:?}");
            assert_eq!(got.to_string().parse::<ComputeDevice>().unwrap(), want);
        }
        for bad in ["gpu", "cuda:", "cuda:x", "cuda:-1", ""] {
            let err = bad.parse::<ComputeDevice>().unwrap_err().to_string();
            assert!(err.contains("cpu, cuda, cuda:N"), "{bad:?}: {err}");
        }
    }

    #[test]
    fn a_gpu_this_build_lacks_names_the_feature_to_build() {
        if cfg!(feature = "cuda") || cfg!(feature = "wgpu") {
            return;
        }
        for (device, feature) in [
            (ComputeDevice::Cuda(1), "cuda"),
            (ComputeDevice::Wgpu, "wgpu"),
        ] {
            let err = device.burn_device().unwrap_err();
            assert_eq!(err, ComputeError::NotBuilt { device, feature });
            let text = err.to_string();
            assert!(text.contains(&format!("--features {feature}")), "{text}");
            assert!(select(device).is_err());
        }
        assert_eq!(ComputeDevice::built(), vec!["cpu"]);
    }

    #[test]
    fn the_cpu_is_chosen_once_and_runs() {
        // Tests share one process: whichever test touches `device` first fixes the CPU.
        select(ComputeDevice::Cpu).unwrap();
        select(ComputeDevice::Cpu).unwrap();
        assert_eq!(chosen(), ComputeDevice::Cpu);
        assert_eq!(device(), Device::flex());
        assert_eq!(
            select(ComputeDevice::Cuda(0)).unwrap_err(),
            ComputeError::AlreadyChosen(ComputeDevice::Cpu)
        );
    }
}
