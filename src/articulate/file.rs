//! `articulated.json` (docs/FORMATS.md section 3, `vocap.articulated/1`):
//! writing, and reading with every rule checked so that a malformed file is
//! refused with an error naming the file and the field.

use super::{ARTICULATED_FORMAT, Articulated, ArticulatedFileError, JointKind};
use std::path::Path;

/// Write `art` as pretty-printed UTF-8 JSON at `path`.
pub fn write_articulated_json(path: &Path, art: &Articulated) -> Result<(), ArticulatedFileError> {
    let text = serde_json::to_string_pretty(art).map_err(|e| ArticulatedFileError::Invalid {
        path: path.to_path_buf(),
        field: ".".into(),
        message: e.to_string(),
    })?;
    std::fs::write(path, text + "\n").map_err(|source| ArticulatedFileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Read and check an `articulated.json` (see [`check_articulated`]).
pub fn read_articulated_json(path: &Path) -> Result<Articulated, ArticulatedFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| ArticulatedFileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let invalid = |field: String, message: String| ArticulatedFileError::Invalid {
        path: path.to_path_buf(),
        field,
        message,
    };
    let de = &mut serde_json::Deserializer::from_str(&text);
    let art: Articulated = serde_path_to_error::deserialize(de)
        .map_err(|e| invalid(e.path().to_string(), e.inner().to_string()))?;
    check_articulated(&art).map_err(|(field, message)| invalid(field, message))?;
    Ok(art)
}

/// The rules of `articulated.json` beyond its JSON shape, as `(field, what
/// is wrong)`: the format string, a positive fps, bone 0 the only root and
/// every parent an earlier bone, finite non-negative lengths, unit
/// directions, a hinge axis exactly for hinges, and per frame one unit
/// quaternion per bone and one observed flag per limb.
pub fn check_articulated(art: &Articulated) -> Result<(), (String, String)> {
    if art.format != ARTICULATED_FORMAT {
        return Err((
            "format".into(),
            format!("`{}` is not `{ARTICULATED_FORMAT}`", art.format),
        ));
    }
    if !(art.fps.is_finite() && art.fps > 0.0) {
        return Err((
            "fps".into(),
            format!("{} is not a positive number", art.fps),
        ));
    }
    if art.bones.is_empty() {
        return Err(("bones".into(), "no bones (bone 0 is the root)".into()));
    }
    let limbs = art
        .bones
        .iter()
        .filter_map(|b| b.limb)
        .max()
        .map_or(0, |m| m + 1);
    for (i, b) in art.bones.iter().enumerate() {
        let at = format!("bones[{i}]");
        match (i, b.parent) {
            (0, None) => {}
            (0, Some(_)) => {
                return Err((format!("{at}.parent"), "bone 0 is the root: null".into()));
            }
            (_, None) => {
                return Err((format!("{at}.parent"), "only bone 0 may be the root".into()));
            }
            (_, Some(p)) if p >= i => {
                return Err((
                    format!("{at}.parent"),
                    format!("{p} is not an earlier bone"),
                ));
            }
            _ => {}
        }
        if !(b.length.is_finite() && b.length >= 0.0) {
            return Err((
                format!("{at}.length"),
                format!("{} is not a length", b.length),
            ));
        }
        let norm = b.direction.iter().map(|c| c * c).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-6 || b.head.iter().any(|c| !c.is_finite()) {
            return Err((
                format!("{at}.direction"),
                "must be a unit vector (head finite)".into(),
            ));
        }
        if (b.joint == JointKind::Hinge) != b.axis.is_some() {
            return Err((
                format!("{at}.axis"),
                "a hinge has an axis, other joints none".into(),
            ));
        }
        if (i == 0) != (b.joint == JointKind::Free) {
            return Err((
                format!("{at}.joint"),
                "the root, and only the root, is free".into(),
            ));
        }
    }
    for (k, f) in art.frames.iter().enumerate() {
        let at = format!("frames[{k}]");
        if f.rotations.len() != art.bones.len() {
            return Err((
                format!("{at}.rotations"),
                format!(
                    "{} rotations for {} bones",
                    f.rotations.len(),
                    art.bones.len()
                ),
            ));
        }
        for (b, q) in f.rotations.iter().enumerate() {
            let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            if (norm - 1.0).abs() >= 1e-6 || norm.is_nan() {
                return Err((
                    format!("{at}.rotations[{b}]"),
                    "not a unit quaternion".into(),
                ));
            }
        }
        if f.observed.len() < limbs {
            return Err((
                format!("{at}.observed"),
                format!("{} flags, the bones name {limbs} limbs", f.observed.len()),
            ));
        }
        if f.root_position.iter().any(|c| !c.is_finite()) || !f.residual.is_finite() {
            return Err((format!("{at}.root_position"), "not finite".into()));
        }
        if k > 0 && f.frame <= art.frames[k - 1].frame {
            return Err((format!("{at}.frame"), "frames must increase".into()));
        }
    }
    Ok(())
}
