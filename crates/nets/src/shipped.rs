//! The models this build embeds: whichever of `models/body-small-deep`,
//! `models/hand-detector-small`, `models/hand-pose-small` and `models/prior-small` the build
//! script found complete (weights and configuration; the model card when there is one). The
//! loaders (`BodyModel::shipped`, `HandDetectorModel::shipped`, `HandPoseModel::shipped`,
//! `Prior::shipped`) read them from here, and `egomocap models` lists them.

use std::fmt;

/// What an embedded model does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// FisheyeViT + the pixel-aligned heatmap head: body-15 from the 256² input.
    Body,
    /// 2D keypoints and in-view flags of both hands from the 256² input.
    HandDetector,
    /// 21 wrist-relative hand joints from an undistorted hand crop.
    HandPose,
    /// The whole-body motion diffusion prior of `egomocap refine`.
    Prior,
}

impl Role {
    /// Every role, in the order the pipeline runs them.
    pub const ALL: [Role; 4] = [Role::Body, Role::HandDetector, Role::HandPose, Role::Prior];

    /// The name `egomocap models --card` takes.
    pub fn name(self) -> &'static str {
        match self {
            Role::Body => "body",
            Role::HandDetector => "hand-detector",
            Role::HandPose => "hand-pose",
            Role::Prior => "prior",
        }
    }

    /// The repository folder the model is embedded from.
    pub fn folder(self) -> &'static str {
        match self {
            Role::Body => "models/body-small-deep",
            Role::HandDetector => "models/hand-detector-small",
            Role::HandPose => "models/hand-pose-small",
            Role::Prior => "models/prior-small",
        }
    }

    /// The model embedded for this role, if the build found it.
    pub fn shipped(self) -> Option<Shipped> {
        match self {
            Role::Body => BODY,
            Role::HandDetector => HAND_DETECTOR,
            Role::HandPose => HAND_POSE,
            Role::Prior => PRIOR,
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Role::Body => "body network",
            Role::HandDetector => "hand detector",
            Role::HandPose => "hand-pose network",
            Role::Prior => "motion prior",
        })
    }
}

/// One embedded model.
#[derive(Debug, Clone, Copy)]
pub struct Shipped {
    /// The configuration JSON (`config.json`; the prior's `prior.json`, with its
    /// normalisation).
    pub config: &'static str,
    /// The safetensors weights.
    pub weights: &'static [u8],
    /// `MODEL_CARD.md`, when the folder has one.
    pub card: Option<&'static str>,
}

/// Counts of the numbers in a safetensors file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WeightCounts {
    /// Numbers in tensors that training changes.
    pub parameters: usize,
    /// Numbers in running statistics (BatchNorm's `running_mean` / `running_var`), which are
    /// stored but not trained by gradients.
    pub statistics: usize,
    /// Tensors in the file.
    pub tensors: usize,
}

impl Shipped {
    /// What the weights hold, read from the safetensors header.
    pub fn counts(&self) -> Result<WeightCounts, String> {
        let st = safetensors::SafeTensors::deserialize(self.weights).map_err(|e| e.to_string())?;
        let mut counts = WeightCounts {
            parameters: 0,
            statistics: 0,
            tensors: 0,
        };
        for (name, view) in st.tensors() {
            let n: usize = view.shape().iter().product();
            if name.ends_with("running_mean") || name.ends_with("running_var") {
                counts.statistics += n;
            } else {
                counts.parameters += n;
            }
            counts.tensors += 1;
        }
        Ok(counts)
    }

    /// The configuration's `name` (the preset it was made from), if it has one.
    pub fn preset(&self) -> Option<String> {
        let v: serde_json::Value = serde_json::from_str(self.config).ok()?;
        v.get("name")
            .or_else(|| v.get("config").and_then(|c| c.get("name")))
            .and_then(|n| n.as_str())
            .map(str::to_string)
    }

    /// The card's title: its first `# ` line without the mark.
    pub fn title(&self) -> Option<&'static str> {
        self.card?
            .lines()
            .find_map(|l| l.strip_prefix("# "))
            .map(str::trim)
    }
}

#[cfg(shipped_model)]
const BODY: Option<Shipped> = Some(Shipped {
    config: include_str!("../../../models/body-small-deep/config.json"),
    weights: include_bytes!("../../../models/body-small-deep/model.safetensors"),
    card: CARD_BODY,
});
#[cfg(not(shipped_model))]
const BODY: Option<Shipped> = None;

#[cfg(shipped_hand_detector)]
const HAND_DETECTOR: Option<Shipped> = Some(Shipped {
    config: include_str!("../../../models/hand-detector-small/config.json"),
    weights: include_bytes!("../../../models/hand-detector-small/model.safetensors"),
    card: CARD_HAND_DETECTOR,
});
#[cfg(not(shipped_hand_detector))]
const HAND_DETECTOR: Option<Shipped> = None;

#[cfg(shipped_hand_pose)]
const HAND_POSE: Option<Shipped> = Some(Shipped {
    config: include_str!("../../../models/hand-pose-small/config.json"),
    weights: include_bytes!("../../../models/hand-pose-small/model.safetensors"),
    card: CARD_HAND_POSE,
});
#[cfg(not(shipped_hand_pose))]
const HAND_POSE: Option<Shipped> = None;

#[cfg(shipped_prior)]
const PRIOR: Option<Shipped> = Some(Shipped {
    config: include_str!("../../../models/prior-small/prior.json"),
    weights: include_bytes!("../../../models/prior-small/model.safetensors"),
    card: CARD_PRIOR,
});
#[cfg(not(shipped_prior))]
const PRIOR: Option<Shipped> = None;

// The cards, each present only when its file is (build.rs sets `<model cfg>_card`).
macro_rules! card {
    ($name:ident, $cfg:ident, $path:literal) => {
        #[cfg($cfg)]
        #[allow(dead_code)]
        const $name: Option<&str> = Some(include_str!($path));
        #[cfg(not($cfg))]
        #[allow(dead_code)]
        const $name: Option<&str> = None;
    };
}
card!(
    CARD_BODY,
    shipped_model_card,
    "../../../models/body-small-deep/MODEL_CARD.md"
);
card!(
    CARD_HAND_DETECTOR,
    shipped_hand_detector_card,
    "../../../models/hand-detector-small/MODEL_CARD.md"
);
card!(
    CARD_HAND_POSE,
    shipped_hand_pose_card,
    "../../../models/hand-pose-small/MODEL_CARD.md"
);
card!(
    CARD_PRIOR,
    shipped_prior_card,
    "../../../models/prior-small/MODEL_CARD.md"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_models_count_their_weights_as_their_cards_say() {
        // The cards state these counts (running statistics included); an independent count
        // of each file's header done outside Rust gave the same totals.
        for (role, total) in [
            (Role::Body, 3_099_137),
            (Role::HandDetector, 1_155_852),
            (Role::HandPose, 5_004_918),
            (Role::Prior, 3_341_931),
        ] {
            let Some(s) = role.shipped() else {
                continue; // a build without models/ (the loaders say so themselves)
            };
            let c = s.counts().unwrap();
            assert_eq!(c.parameters + c.statistics, total, "{role}");
            assert!(
                c.parameters > c.statistics && c.tensors > 10,
                "{role}: {c:?}"
            );
            assert!(
                s.title().is_some_and(|t| !t.is_empty()),
                "{role}: no card title"
            );
        }
    }

    #[test]
    fn roles_name_their_folders_and_presets() {
        assert_eq!(
            Role::ALL.map(Role::name),
            ["body", "hand-detector", "hand-pose", "prior"]
        );
        if let Some(s) = Role::Body.shipped() {
            assert_eq!(s.preset().as_deref(), Some("small-deep"));
        }
        for role in Role::ALL {
            assert!(role.folder().starts_with("models/"));
        }
        let broken = Shipped {
            config: "{}",
            weights: b"not safetensors",
            card: Some("no title here"),
        };
        assert!(broken.counts().is_err());
        assert_eq!(broken.preset(), None);
        assert_eq!(broken.title(), None);
    }
}
