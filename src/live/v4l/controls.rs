//! V4L2 controls from the rig config: the fixed exposure, white balance
//! and gain (each with its automatic mode switched off first), and any
//! further control by name or numeric ID. Names are matched as
//! `v4l2-ctl --list-ctrls` prints them: the driver's name lower-cased, every
//! run of other characters an underscore ("Exposure Time, Absolute" is
//! `exposure_time_absolute`).

use crate::live::rig::RigCamera;

/// V4L2_CID_EXPOSURE_AUTO (menu; 1 = manual exposure).
pub const CID_EXPOSURE_AUTO: u32 = 0x009a_0901;
/// V4L2_CID_EXPOSURE_ABSOLUTE (units of 100 us).
pub const CID_EXPOSURE_ABSOLUTE: u32 = 0x009a_0902;
/// V4L2_CID_AUTO_WHITE_BALANCE (boolean).
pub const CID_AUTO_WHITE_BALANCE: u32 = 0x0098_090c;
/// V4L2_CID_WHITE_BALANCE_TEMPERATURE (kelvin).
pub const CID_WHITE_BALANCE_TEMPERATURE: u32 = 0x0098_091a;
/// V4L2_CID_AUTOGAIN (boolean).
pub const CID_AUTOGAIN: u32 = 0x0098_0912;
/// V4L2_CID_GAIN.
pub const CID_GAIN: u32 = 0x0098_0913;
/// V4L2_EXPOSURE_MANUAL, the value of CID_EXPOSURE_AUTO for manual.
pub const EXPOSURE_MANUAL: i64 = 1;

/// A control to set: by ID, or by the name given in the rig file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ControlRef {
    /// A V4L2 control ID.
    Id(u32),
    /// A control name as in `v4l2-ctl --list-ctrls`.
    Name(String),
}

/// One control to set, in order, and what the rig file called it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControlSetting {
    /// The control.
    pub control: ControlRef,
    /// Its value.
    pub value: i64,
    /// What the rig file called it (for warnings: `exposure`, `gain`, ...).
    pub label: String,
    /// Whether the camera may lack it silently (the automatic-mode
    /// switches, which some cameras do not have).
    pub optional: bool,
}

/// `v4l2-ctl`'s name of a driver's control name.
pub fn normalize_name(name: &str) -> String {
    let mut out = String::new();
    for ch in name.chars() {
        if ch.is_ascii_alphanumeric() {
            out.push(ch.to_ascii_lowercase());
        } else if !out.ends_with('_') && !out.is_empty() {
            out.push('_');
        }
    }
    out.trim_end_matches('_').to_string()
}

/// A control key of the rig file: a number (`"0x009a0902"`, `"10094850"`)
/// is an ID, anything else a name.
pub fn parse_ref(key: &str) -> ControlRef {
    let k = key.trim();
    let id = match k.strip_prefix("0x").or_else(|| k.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(hex, 16).ok(),
        None => k.parse::<u32>().ok(),
    };
    id.map_or_else(|| ControlRef::Name(normalize_name(k)), ControlRef::Id)
}

/// The controls to set on `camera`, in order: automatic modes off before
/// the fixed values, then the further controls.
pub fn plan(camera: &RigCamera) -> Vec<ControlSetting> {
    let mut out = Vec::new();
    let mut push = |id: u32, value: i64, label: &str, optional: bool| {
        out.push(ControlSetting {
            control: ControlRef::Id(id),
            value,
            label: label.into(),
            optional,
        })
    };
    if let Some(e) = camera.exposure {
        push(
            CID_EXPOSURE_AUTO,
            EXPOSURE_MANUAL,
            "exposure (auto off)",
            true,
        );
        push(CID_EXPOSURE_ABSOLUTE, e, "exposure", false);
    }
    if let Some(w) = camera.white_balance {
        push(CID_AUTO_WHITE_BALANCE, 0, "white_balance (auto off)", true);
        push(CID_WHITE_BALANCE_TEMPERATURE, w, "white_balance", false);
    }
    if let Some(g) = camera.gain {
        push(CID_AUTOGAIN, 0, "gain (auto off)", true);
        push(CID_GAIN, g, "gain", false);
    }
    for (key, &value) in &camera.controls {
        out.push(ControlSetting {
            control: parse_ref(key),
            value,
            label: key.clone(),
            optional: false,
        });
    }
    out
}

/// The ID of `control` among the camera's `(id, driver name)` controls.
pub fn resolve(control: &ControlRef, available: &[(u32, String)]) -> Option<u32> {
    match control {
        ControlRef::Id(id) => available.iter().any(|(a, _)| a == id).then_some(*id),
        ControlRef::Name(n) => available
            .iter()
            .find(|(_, name)| normalize_name(name) == *n)
            .map(|(id, _)| *id),
    }
}

/// The warning for a control the camera lacks.
pub fn missing_warning(camera: &str, setting: &ControlSetting) -> String {
    format!(
        "camera {camera}: it has no control `{}` (set to {} in the rig config); left as it is",
        setting.label, setting.value
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::v4l::format::PixelFormat;
    use std::collections::BTreeMap;

    fn camera() -> RigCamera {
        RigCamera {
            name: "cam03".into(),
            device: "/dev/video6".into(),
            width: 640,
            height: 480,
            fps: 30.0,
            pixel_format: PixelFormat::Mjpeg,
            exposure: Some(156),
            white_balance: None,
            gain: Some(0),
            controls: BTreeMap::from([
                ("Power Line Frequency".to_string(), 1),
                ("0x009a090a".to_string(), 0),
            ]),
        }
    }

    #[test]
    fn driver_names_match_as_v4l2_ctl_prints_them() {
        assert_eq!(
            normalize_name("Exposure Time, Absolute"),
            "exposure_time_absolute"
        );
        assert_eq!(
            normalize_name("White Balance, Automatic"),
            "white_balance_automatic"
        );
        assert_eq!(
            parse_ref("0x009a0902"),
            ControlRef::Id(CID_EXPOSURE_ABSOLUTE)
        );
        assert_eq!(
            parse_ref("power_line_frequency"),
            ControlRef::Name("power_line_frequency".into())
        );
    }

    #[test]
    fn automatic_modes_are_switched_off_before_the_fixed_values() {
        let p = plan(&camera());
        let ids: Vec<_> = p.iter().map(|s| s.control.clone()).collect();
        assert_eq!(ids[0], ControlRef::Id(CID_EXPOSURE_AUTO));
        assert_eq!(ids[1], ControlRef::Id(CID_EXPOSURE_ABSOLUTE));
        assert_eq!(p[1].value, 156);
        assert_eq!(ids[2], ControlRef::Id(CID_AUTOGAIN));
        assert_eq!(ids[3], ControlRef::Id(CID_GAIN));
        assert_eq!(p.len(), 6, "no white balance asked; two further controls");
    }

    #[test]
    fn a_control_the_camera_lacks_is_a_warning_naming_camera_and_control() {
        let available = vec![
            (CID_EXPOSURE_ABSOLUTE, "Exposure Time, Absolute".to_string()),
            (0x0098_0918, "Power Line Frequency".to_string()),
        ];
        let p = plan(&camera());
        let resolved: Vec<Option<u32>> =
            p.iter().map(|s| resolve(&s.control, &available)).collect();
        assert_eq!(resolved[1], Some(CID_EXPOSURE_ABSOLUTE));
        assert_eq!(resolved[3], None, "no gain control");
        let by_name = p
            .iter()
            .position(|s| s.label == "Power Line Frequency")
            .unwrap();
        assert_eq!(resolved[by_name], Some(0x0098_0918));
        let w = missing_warning("cam03", &p[3]);
        assert!(w.contains("cam03") && w.contains("`gain`"), "{w}");
    }
}
