//! The synthetic ground truth file `<session>.truth.json`, format
//! `vocap.truth/1` (docs/FORMATS.md section 4): per frame, every limb tip (centre
//! of its end cap, and whether it is visible or tucked) and every bone (a
//! tapered capsule), in world coordinates. `vocap synth` writes it beside
//! the session directory, never inside it.
//!
//! Limb bones are named `<tip name>.<k>` (k = 1 proximal), so a bone's limb
//! is its name before the last dot; body bones carry other part names
//! (`torso.1`, `hump.1`, ...).

use super::CreaturePose;
use super::creature::Creature;
use crate::geometry::{Capsule, Point3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `format` string of this version of the file.
pub const TRUTH_FORMAT: &str = "vocap.truth/1";

/// Errors reading or writing a truth file; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    /// The file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The truth file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is not valid JSON or misses / mistypes a field: names the
    /// field's JSON path (when known), line and column.
    #[error(
        "{}{}: {}",
        path.display(),
        field.as_ref().map(|f| format!(": field `{f}`")).unwrap_or_default(),
        crate::session::plain_serde_message(&source.to_string())
    )]
    Json {
        /// The truth file.
        path: PathBuf,
        /// The field, as a JSON path (`frames[3].tips[1].visible`), when
        /// known.
        field: Option<String>,
        /// The underlying error.
        source: serde_json::Error,
    },
    /// The `format` field is not [`TRUTH_FORMAT`].
    #[error("{}: field `format` is `{found}`, expected `{TRUTH_FORMAT}`", path.display())]
    Format {
        /// The truth file.
        path: PathBuf,
        /// The format found.
        found: String,
    },
    /// A field has an impossible value.
    #[error("{}: field `{field}`: {message}", path.display())]
    Invalid {
        /// The truth file.
        path: PathBuf,
        /// The field, as a JSON path (`frames[3].tips[1].name`).
        field: String,
        /// What is wrong with it.
        message: String,
    },
}

/// The ground truth of a synthetic sequence (docs/FORMATS.md 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Always [`TRUTH_FORMAT`].
    pub format: String,
    /// The creature's kind name (`starfish`, `quadruped`, ...).
    pub creature: String,
    /// Length unit of every position and radius (`m`).
    pub units: String,
    /// Frames per second; frame `i` shows the creature at `i / fps` s.
    pub fps: f64,
    /// Tip names, in the order of every frame's `tips`.
    pub tip_names: Vec<String>,
    /// One entry per rendered frame, in frame order.
    pub frames: Vec<TruthFrame>,
}

/// The truth of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthFrame {
    /// Session frame index.
    pub frame: usize,
    /// Every limb tip, in the order of [`Truth::tip_names`].
    pub tips: Vec<TruthTip>,
    /// Every bone, body first.
    pub bones: Vec<TruthBone>,
}

/// A limb tip in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthTip {
    /// Tip name.
    pub name: String,
    /// Centre of the tip's end cap, world coordinates.
    pub position: [f64; 3],
    /// False where the tip is tucked against the body (it cannot appear in
    /// a silhouette).
    pub visible: bool,
}

/// A bone in one frame: a tapered capsule, world coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthBone {
    /// Bone name, `<part>.<k>`.
    pub name: String,
    /// Proximal end of the axis.
    pub a: [f64; 3],
    /// Distal end of the axis.
    pub b: [f64; 3],
    /// Radius at `a`.
    pub radius_a: f64,
    /// Radius at `b`.
    pub radius_b: f64,
}

impl TruthBone {
    /// The bone as a capsule.
    pub fn capsule(&self) -> Capsule {
        Capsule::new(
            Point3::from(self.a),
            Point3::from(self.b),
            self.radius_a,
            self.radius_b,
        )
    }
}

impl Truth {
    /// The truth of `creature` over `frames` (session frame index and the
    /// pose shown in it), at `fps` frames per second, in metres.
    pub fn new(
        creature: &Creature,
        fps: f64,
        frames: impl IntoIterator<Item = (usize, CreaturePose)>,
    ) -> Self {
        let frames = frames
            .into_iter()
            .map(|(frame, pose)| TruthFrame {
                frame,
                tips: pose
                    .tips
                    .iter()
                    .map(|t| TruthTip {
                        name: t.name.clone(),
                        position: t.position.into(),
                        visible: t.visible,
                    })
                    .collect(),
                bones: pose
                    .bones
                    .iter()
                    .map(|b| TruthBone {
                        name: b.name.clone(),
                        a: b.capsule.a.into(),
                        b: b.capsule.b.into(),
                        radius_a: b.capsule.radius_a,
                        radius_b: b.capsule.radius_b,
                    })
                    .collect(),
            })
            .collect();
        Self {
            format: TRUTH_FORMAT.to_string(),
            creature: creature.kind().to_string(),
            units: "m".to_string(),
            fps,
            tip_names: creature.tip_names(),
            frames,
        }
    }

    /// The truth of frames `0..count` of `creature`, frame `i` posed at
    /// `i / fps` seconds.
    pub fn sample(creature: &Creature, fps: f64, count: usize) -> Self {
        Self::new(
            creature,
            fps,
            (0..count).map(|i| (i, creature.pose(i as f64 / fps))),
        )
    }

    /// Write the file (pretty-printed JSON).
    pub fn save(&self, path: &Path) -> Result<(), TruthError> {
        let text = serde_json::to_string_pretty(self).map_err(|source| TruthError::Json {
            path: path.to_path_buf(),
            field: None,
            source,
        })?;
        std::fs::write(path, text).map_err(|source| TruthError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Read and validate a truth file.
    pub fn load(path: &Path) -> Result<Self, TruthError> {
        let text = std::fs::read_to_string(path).map_err(|source| TruthError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text, path)
    }

    /// Parse and validate the text of a truth file; `path` names it in
    /// errors. The `format` is checked before any other field, so a file
    /// of another format is reported as such.
    pub fn from_json(text: &str, path: &Path) -> Result<Self, TruthError> {
        // As serde_json::from_str (line and column in the message), and
        // naming the field's path.
        fn parse<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T, TruthError> {
            let json_error = |field: Option<String>, source| TruthError::Json {
                path: path.to_path_buf(),
                field,
                source,
            };
            let mut de = serde_json::Deserializer::from_str(text);
            let value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
                let field = e.path().to_string();
                json_error((field != ".").then_some(field), e.into_inner())
            })?;
            de.end().map_err(|e| json_error(None, e))?;
            Ok(value)
        }
        #[derive(Deserialize)]
        struct Header {
            format: String,
        }
        let header: Header = parse(text, path)?;
        if header.format != TRUTH_FORMAT {
            return Err(TruthError::Format {
                path: path.to_path_buf(),
                found: header.format,
            });
        }
        let truth: Truth = parse(text, path)?;
        truth.validate(path)?;
        Ok(truth)
    }

    /// Check what serde cannot: positive fps, tips in `tip_names` order,
    /// finite coordinates, non-negative radii.
    fn validate(&self, path: &Path) -> Result<(), TruthError> {
        let invalid = |field: String, message: String| TruthError::Invalid {
            path: path.to_path_buf(),
            field,
            message,
        };
        if !(self.fps > 0.0 && self.fps.is_finite()) {
            return Err(invalid(
                "fps".into(),
                format!("{} is not a positive frame rate", self.fps),
            ));
        }
        let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
        for (i, frame) in self.frames.iter().enumerate() {
            if frame.tips.len() != self.tip_names.len() {
                return Err(invalid(
                    format!("frames[{i}].tips"),
                    format!(
                        "{} tips, expected {} (tip_names)",
                        frame.tips.len(),
                        self.tip_names.len()
                    ),
                ));
            }
            for (k, (tip, name)) in frame.tips.iter().zip(&self.tip_names).enumerate() {
                if &tip.name != name {
                    return Err(invalid(
                        format!("frames[{i}].tips[{k}].name"),
                        format!("`{}`, expected `{name}` (tip_names[{k}])", tip.name),
                    ));
                }
                if !finite(&tip.position) {
                    return Err(invalid(
                        format!("frames[{i}].tips[{k}].position"),
                        "not finite".into(),
                    ));
                }
            }
            for (k, bone) in frame.bones.iter().enumerate() {
                if !(finite(&bone.a) && finite(&bone.b)) {
                    return Err(invalid(
                        format!("frames[{i}].bones[{k}]"),
                        "axis end not finite".into(),
                    ));
                }
                if !(bone.radius_a >= 0.0 && bone.radius_b >= 0.0) {
                    return Err(invalid(
                        format!("frames[{i}].bones[{k}]"),
                        format!(
                            "radii {} and {} must be non-negative",
                            bone.radius_a, bone.radius_b
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::synthetic::creature::CreatureKind;

    fn starfish_truth() -> Truth {
        let c = Creature::new(CreatureKind::Starfish, 1.0).unwrap();
        Truth::sample(&c, 30.0, 3)
    }

    #[test]
    fn save_and_load_round_trip() {
        let truth = Truth::sample(&Creature::new(CreatureKind::Biped, 1.0).unwrap(), 30.0, 60);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("demo.truth.json");
        truth.save(&path).unwrap();
        // Exact, not approximate: every f64 survives the text.
        assert!(
            Truth::load(&path).unwrap() == truth,
            "the loaded truth differs"
        );
        // The biped tucks an arm within these frames: visibility survives.
        assert!(
            truth
                .frames
                .iter()
                .any(|f| f.tips.iter().any(|t| !t.visible))
        );
    }

    #[test]
    fn the_file_has_the_fields_of_formats_md() {
        let value = serde_json::to_value(starfish_truth()).unwrap();
        assert_eq!(value["format"], "vocap.truth/1");
        assert_eq!(value["creature"], "starfish");
        assert_eq!(value["units"], "m");
        assert_eq!(value["fps"], 30.0);
        assert_eq!(value["tip_names"][0], "arm0");
        let frame = &value["frames"][1];
        assert_eq!(frame["frame"], 1);
        let tip = &frame["tips"][0];
        assert_eq!(tip["name"], "arm0");
        assert_eq!(tip["position"].as_array().unwrap().len(), 3);
        assert!(tip["visible"].is_boolean());
        let bone = frame["bones"]
            .as_array()
            .unwrap()
            .iter()
            .find(|b| b["name"] == "arm0.1")
            .unwrap();
        for key in ["a", "b"] {
            assert_eq!(bone[key].as_array().unwrap().len(), 3);
        }
        assert!(bone["radius_a"].is_f64() && bone["radius_b"].is_f64());
        let keys = |v: &serde_json::Value| {
            let mut k: Vec<_> = v.as_object().unwrap().keys().cloned().collect();
            k.sort();
            k
        };
        assert_eq!(
            keys(&value),
            ["creature", "format", "fps", "frames", "tip_names", "units"]
        );
        assert_eq!(keys(frame), ["bones", "frame", "tips"]);
        assert_eq!(keys(tip), ["name", "position", "visible"]);
        assert_eq!(keys(bone), ["a", "b", "name", "radius_a", "radius_b"]);
    }

    #[test]
    fn positions_are_the_poses_tips_and_bones() {
        let c = Creature::new(CreatureKind::Tarantula, 1.0).unwrap();
        let truth = Truth::sample(&c, 25.0, 5);
        let pose = c.pose(4.0 / 25.0);
        let frame = &truth.frames[4];
        assert_eq!(frame.tips.len(), 11);
        for (t, p) in frame.tips.iter().zip(&pose.tips) {
            assert_eq!(Point3::from(t.position), p.position);
        }
        for (b, p) in frame.bones.iter().zip(&pose.bones) {
            assert_eq!(b.capsule(), p.capsule);
        }
    }

    #[test]
    fn wrong_format_and_bad_fields_are_rejected_naming_the_file() {
        let path = Path::new("bad.truth.json");
        let mut value = serde_json::to_value(starfish_truth()).unwrap();
        value["format"] = "vocap.spine/1".into();
        let err = Truth::from_json(&value.to_string(), path).unwrap_err();
        assert!(matches!(err, TruthError::Format { .. }));
        assert!(
            err.to_string().contains("bad.truth.json") && err.to_string().contains("vocap.spine/1")
        );

        let mut value = serde_json::to_value(starfish_truth()).unwrap();
        value["frames"][2]["tips"][1]["name"] = "arm9".into();
        let err = Truth::from_json(&value.to_string(), path)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("bad.truth.json") && err.contains("frames[2].tips[1].name"),
            "{err}"
        );

        let mut value = serde_json::to_value(starfish_truth()).unwrap();
        value.as_object_mut().unwrap().remove("fps");
        let err = Truth::from_json(&value.to_string(), path)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("bad.truth.json") && err.contains("fps"),
            "{err}"
        );

        let mut value = serde_json::to_value(starfish_truth()).unwrap();
        value["frames"][0]["bones"][0]["radius_a"] = (-1.0).into();
        let err = Truth::from_json(&value.to_string(), path)
            .unwrap_err()
            .to_string();
        assert!(err.contains("frames[0].bones[0]"), "{err}");

        let mut value = serde_json::to_value(starfish_truth()).unwrap();
        value["frames"][1]["tips"][0]["visible"] = "yes".into();
        let err = Truth::from_json(&value.to_string(), path)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("bad.truth.json") && err.contains("`frames[1].tips[0].visible`"),
            "{err}"
        );

        let mut value = serde_json::to_value(starfish_truth()).unwrap();
        value["frames"][2]["frame"] = (-2).into();
        let err = Truth::from_json(&value.to_string(), path)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("`frames[2].frame`") && err.contains("a non-negative integer"),
            "{err}"
        );
        assert!(!err.contains("usize"), "{err}");

        let err = Truth::from_json("{\"format\": ", path)
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("bad.truth.json: "), "{err}");

        let err = Truth::load(Path::new("/nonexistent/x.truth.json"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("/nonexistent/x.truth.json"), "{err}");
    }
}
