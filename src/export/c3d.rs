//! C3D export (the biomechanics standard binary marker file, c3d.org; read
//! by Vicon Nexus, Qualisys, Visual3D, OpenSim, ezc3d, the `c3d` Python
//! package): every Spine node is a named virtual marker (`LIMB03_NODE07`,
//! the names of [`node_name`](super::node_name), as in TRC) over time.
//!
//! Layout (512-byte blocks, Intel little-endian, 32-bit IEEE floats):
//!
//! - Block 1, the header: parameter section at block 2 (key 0x50), marker
//!   count, no analog channels, first and last frame (1-based: session frame
//!   index + 1, as TRC's `OrigDataStartFrame`), `POINT:SCALE`, the data
//!   start block and the frame rate (the session's fps).
//! - Blocks 2..: the parameter section (processor type 84, Intel). Groups
//!   `POINT` (`USED`, `FRAMES`, `DATA_START`, `SCALE`, `RATE`, `UNITS` = the
//!   Spine's `units`, `LABELS`, `DESCRIPTIONS` with `LABELS2`,
//!   `DESCRIPTIONS2`, ... for every further 255 markers, `X_SCREEN` = `+X`
//!   and `Y_SCREEN` = `+Z` since the world is z up), `ANALOG` (`USED` = 0,
//!   `RATE` = 0), `TRIAL` (`ACTUAL_START_FIELD`, `ACTUAL_END_FIELD`,
//!   `CAMERA_RATE`) and `MANUFACTURER` (`COMPANY`, `SOFTWARE`,
//!   `VERSION_LABEL`).
//! - Then the data: one record per frame from the first to the last session
//!   frame of the Spine, every marker as four floats `x y z r` (world
//!   coordinates, z up, in `units`). `POINT:SCALE` is negative (float
//!   data); its magnitude, a thousandth of the unit, scales the residual.
//!
//! The fourth word, as the C3D convention reads it (its integer value: low
//! byte the residual in `|POINT:SCALE|` units, high byte the camera mask,
//! negative = invalid):
//!
//! - `observed: true` (the limb was seen in that frame): `257.0` (0x0101),
//!   residual 1 (the smallest positive: a measured point; vocap has no
//!   per-marker reconstruction residual, so it says "measured", not how
//!   well) and one camera bit. Both bytes are set because readers disagree
//!   on their order: the C3D guide and the `c3d` package read the residual
//!   from the low byte, ezc3d from the high byte; 0x0101 reads as residual
//!   1 in both.
//! - `observed: false` (the limb was interpolated): `0.0`, which the C3D
//!   convention reserves for valid points that were modelled (interpolated
//!   or filtered), so readers keep the positions and gap-fill tools can tell
//!   them apart.
//! - A session frame inside the Spine's range with no pose (a frame that
//!   produced no mesh): every marker `0 0 0 -1`, the invalid point; C3D
//!   frames are uniformly spaced, so the gap stays a gap in time.

use super::{ExportError, MarkerSet, check_exportable};
use crate::spine::Spine;

/// C3D block size, bytes.
const BLOCK: usize = 512;
/// Processor type of the parameter section: Intel (little-endian floats).
const PROCESSOR_INTEL: u8 = 84;
/// The key of the header and parameter section.
const KEY: u8 = 0x50;
/// Most labels in one `LABELS` parameter (its count is one byte).
const LABELS_PER_PARAMETER: usize = 255;
/// The fourth word of a measured point: 0x0101, residual 1 and one camera
/// bit, whichever byte a reader takes the residual from.
pub const RESIDUAL_OBSERVED: f32 = 257.0;
/// The fourth word of a modelled (interpolated) point.
pub const RESIDUAL_INTERPOLATED: f32 = 0.0;
/// The fourth word of an invalid point (a frame with no pose).
pub const RESIDUAL_INVALID: f32 = -1.0;

/// The Spine as a C3D file (see the module doc). Refuses a Spine with no
/// poses or limbs, more than 65535 markers, or a frame range beyond the
/// header's 16-bit frame numbers (session frame 65534).
pub fn to_c3d(spine: &Spine) -> Result<Vec<u8>, ExportError> {
    check_exportable(spine, "c3d")?;
    markers_to_c3d(&MarkerSet::of_spine(spine))
}

/// Any named markers over time (the Spine's nodes, the articulated
/// skeleton's joint centres) as a C3D file, laid out as the module doc says;
/// a marker's `observed: false` is the modelled residual 0.
pub fn markers_to_c3d(set: &MarkerSet) -> Result<Vec<u8>, ExportError> {
    if set.frames.is_empty() || set.names.is_empty() {
        return Err(ExportError::Unsupported {
            format: "c3d",
            what: format!(
                "{} markers in {} frames: nothing to write",
                set.names.len(),
                set.frames.len()
            ),
        });
    }
    let unsupported = |what: String| ExportError::Unsupported {
        format: "c3d",
        what,
    };
    let count = u16::try_from(set.names.len()).map_err(|_| {
        unsupported(format!(
            "{} markers: C3D counts at most 65535",
            set.names.len()
        ))
    })?;
    let (first, last) = (set.frames[0].frame, set.frames[set.frames.len() - 1].frame);
    if set.frames.windows(2).any(|w| w[1].frame <= w[0].frame) {
        return Err(unsupported(
            "pose frames are not in increasing order".into(),
        ));
    }
    let (first1, last1) = (first + 1, last + 1);
    let last_u16 = u16::try_from(last1).map_err(|_| {
        unsupported(format!(
            "session frame {last}: the C3D header numbers frames up to 65535"
        ))
    })?;
    let span = last1 - first1 + 1;
    let fps = set.fps as f32;
    let scale = -residual_unit(&set.units);

    let (mut params, data_start_at) = parameters(set, span, fps, scale, first1, last1)?;
    let param_blocks = params.len() / BLOCK;
    let data_start = 2 + param_blocks;
    let data_start_u16 = u16::try_from(data_start)
        .ok()
        .filter(|_| param_blocks <= 255)
        .ok_or_else(|| unsupported("the parameter section is over 255 blocks".into()))?;
    // The parameters name the data start block: it is known once the
    // section's size is (the value is an int16 scalar at a fixed place).
    put_u16(&mut params, data_start_at, data_start_u16);

    let mut out = vec![0u8; BLOCK];
    out[0] = 2;
    out[1] = KEY;
    put_u16(&mut out, 2, count);
    put_u16(&mut out, 4, 0); // analog measurements per frame
    put_u16(&mut out, 6, first1 as u16); // first1 <= last1 <= 65535
    put_u16(&mut out, 8, last_u16);
    put_u16(&mut out, 10, 0); // maximum interpolation gap
    out[12..16].copy_from_slice(&scale.to_le_bytes());
    put_u16(&mut out, 16, data_start_u16);
    put_u16(&mut out, 18, 0); // analog samples per frame
    out[20..24].copy_from_slice(&fps.to_le_bytes());

    out.extend_from_slice(&params);
    out.resize(data_start_to_offset(data_start), 0);

    let mut pose_at = vec![None; span];
    for (k, f) in set.frames.iter().enumerate() {
        pose_at[f.frame - first] = Some(k);
    }
    out.reserve(span * set.names.len() * 16);
    for slot in &pose_at {
        for m in 0..set.names.len() {
            let (p, r) = match slot {
                Some(k) => {
                    let f = &set.frames[*k];
                    let r = if f.observed[m] {
                        RESIDUAL_OBSERVED
                    } else {
                        RESIDUAL_INTERPOLATED
                    };
                    (f.positions[m].map(|v| v as f32), r)
                }
                None => ([0.0; 3], RESIDUAL_INVALID),
            };
            for v in [p[0], p[1], p[2], r] {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    out.resize(out.len().div_ceil(BLOCK) * BLOCK, 0);
    Ok(out)
}

/// `|POINT:SCALE|`: the residual unit, a thousandth of the length unit.
fn residual_unit(_units: &str) -> f32 {
    1e-3
}

/// Byte offset of 1-based block `block`.
fn data_start_to_offset(block: usize) -> usize {
    (block - 1) * BLOCK
}

fn put_u16(buf: &mut [u8], at: usize, v: u16) {
    buf[at..at + 2].copy_from_slice(&v.to_le_bytes());
}

/// A parameter's value: its C3D type code, dimensions and bytes.
struct Value {
    /// -1 char, 1 byte, 2 int16, 4 float.
    kind: i8,
    dims: Vec<u8>,
    bytes: Vec<u8>,
}

impl Value {
    fn int16(v: i16) -> Self {
        Self {
            kind: 2,
            dims: vec![],
            bytes: v.to_le_bytes().to_vec(),
        }
    }
    fn int16s(v: &[i16]) -> Self {
        Self {
            kind: 2,
            dims: vec![v.len() as u8],
            bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
    fn float(v: f32) -> Self {
        Self {
            kind: 4,
            dims: vec![],
            bytes: v.to_le_bytes().to_vec(),
        }
    }
    fn text(s: &str) -> Self {
        Self {
            kind: -1,
            dims: vec![s.len() as u8],
            bytes: s.as_bytes().to_vec(),
        }
    }
    /// An array of strings, each padded with spaces to the longest.
    fn texts(items: &[String]) -> Self {
        let width = items.iter().map(String::len).max().unwrap_or(0).max(1);
        let mut bytes = Vec::with_capacity(width * items.len());
        for s in items {
            bytes.extend_from_slice(s.as_bytes());
            bytes.resize(bytes.len() + width - s.len(), b' ');
        }
        Self {
            kind: -1,
            dims: vec![width as u8, items.len() as u8],
            bytes,
        }
    }
}

/// The parameter section being written: groups and parameters, each
/// with its offset to the next item.
struct Section {
    bytes: Vec<u8>,
    /// Byte offset (in `bytes`) of `POINT:DATA_START`'s value.
    data_start_at: Option<usize>,
}

impl Section {
    fn new() -> Self {
        Self {
            bytes: vec![1, KEY, 0, PROCESSOR_INTEL],
            data_start_at: None,
        }
    }

    /// One item: name, id (negative for a group), then `rest` after the
    /// offset word (which counts itself and `rest`).
    fn item(&mut self, name: &str, id: i8, rest: &[u8]) {
        self.bytes.push(name.len() as u8);
        self.bytes.push(id as u8);
        self.bytes.extend_from_slice(name.as_bytes());
        let offset = (2 + rest.len()) as i16;
        self.bytes.extend_from_slice(&offset.to_le_bytes());
        self.bytes.extend_from_slice(rest);
    }

    fn group(&mut self, id: i8, name: &str, description: &str) {
        let mut rest = vec![description.len() as u8];
        rest.extend_from_slice(description.as_bytes());
        self.item(name, -id, &rest);
    }

    fn param(&mut self, group: i8, name: &str, description: &str, value: Value) {
        let mut rest = vec![value.kind as u8, value.dims.len() as u8];
        rest.extend_from_slice(&value.dims);
        let value_at = rest.len();
        rest.extend_from_slice(&value.bytes);
        rest.push(description.len() as u8);
        rest.extend_from_slice(description.as_bytes());
        if group == POINT && name == "DATA_START" {
            // name length, id, name, offset word, then `rest`.
            self.data_start_at = Some(self.bytes.len() + 2 + name.len() + 2 + value_at);
        }
        self.item(name, group, &rest);
    }

    /// The section padded to whole blocks (a zero name length ends it),
    /// its block count in byte 2.
    fn finish(mut self) -> (Vec<u8>, Option<usize>) {
        let blocks = (self.bytes.len() + 2).div_ceil(BLOCK);
        self.bytes.resize(blocks * BLOCK, 0);
        self.bytes[2] = blocks.min(255) as u8;
        (self.bytes, self.data_start_at)
    }
}

const POINT: i8 = 1;
const ANALOG: i8 = 2;
const TRIAL: i8 = 3;
const MANUFACTURER: i8 = 4;

/// The parameter section in whole blocks, with `POINT:DATA_START` zero,
/// and the byte offset of that value.
fn parameters(
    set: &MarkerSet,
    span: usize,
    fps: f32,
    scale: f32,
    first1: usize,
    last1: usize,
) -> Result<(Vec<u8>, usize), ExportError> {
    let unsupported = |what: String| ExportError::Unsupported {
        format: "c3d",
        what,
    };
    if set.units.is_empty() || set.units.len() > 255 || !set.units.is_ascii() {
        return Err(unsupported(format!(
            "units `{}` must be 1 to 255 ASCII characters",
            set.units
        )));
    }
    let mut s = Section::new();
    s.group(POINT, "POINT", "3D point parameters: the markers");
    // USED and FRAMES are read as unsigned 16-bit words.
    s.param(
        POINT,
        "USED",
        "markers per frame",
        Value::int16(set.names.len() as u16 as i16),
    );
    s.param(POINT, "FRAMES", "frames", Value::int16(span as u16 as i16));
    s.param(
        POINT,
        "DATA_START",
        "first block of the data",
        Value::int16(0),
    );
    s.param(
        POINT,
        "SCALE",
        "negative: float data; magnitude scales the residual",
        Value::float(scale),
    );
    s.param(POINT, "RATE", "frames per second", Value::float(fps));
    s.param(POINT, "UNITS", "length unit", Value::text(&set.units));
    s.param(POINT, "X_SCREEN", "world x to the right", Value::text("+X"));
    s.param(POINT, "Y_SCREEN", "world z up", Value::text("+Z"));
    let (names, descriptions) = (&set.names, &set.descriptions);
    for (i, (labels, descs)) in names
        .chunks(LABELS_PER_PARAMETER)
        .zip(descriptions.chunks(LABELS_PER_PARAMETER))
        .enumerate()
    {
        let suffix = if i == 0 {
            String::new()
        } else {
            (i + 1).to_string()
        };
        s.param(
            POINT,
            &format!("LABELS{suffix}"),
            "marker names",
            Value::texts(labels),
        );
        s.param(
            POINT,
            &format!("DESCRIPTIONS{suffix}"),
            "marker descriptions",
            Value::texts(descs),
        );
    }
    s.group(ANALOG, "ANALOG", "analog data: none");
    s.param(ANALOG, "USED", "analog channels", Value::int16(0));
    s.param(
        ANALOG,
        "RATE",
        "analog samples per second",
        Value::float(0.0),
    );
    s.group(TRIAL, "TRIAL", "the trial");
    let field = |f: usize| [(f & 0xffff) as u16 as i16, (f >> 16) as u16 as i16];
    s.param(
        TRIAL,
        "ACTUAL_START_FIELD",
        "first frame (low, high word)",
        Value::int16s(&field(first1)),
    );
    s.param(
        TRIAL,
        "ACTUAL_END_FIELD",
        "last frame (low, high word)",
        Value::int16s(&field(last1)),
    );
    s.param(TRIAL, "CAMERA_RATE", "frames per second", Value::float(fps));
    s.group(
        MANUFACTURER,
        "MANUFACTURER",
        "the software that wrote the file",
    );
    s.param(MANUFACTURER, "COMPANY", "", Value::text("vocap"));
    s.param(
        MANUFACTURER,
        "SOFTWARE",
        "",
        Value::text("vocap export --format c3d"),
    );
    s.param(
        MANUFACTURER,
        "VERSION_LABEL",
        "",
        Value::text(env!("CARGO_PKG_VERSION")),
    );
    let (bytes, at) = s.finish();
    Ok((bytes, at.expect("POINT:DATA_START is always written")))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::source::synthetic::creature::{Creature, CreatureKind};
    use crate::spine::synthetic::{TruthSkeletonOptions, truth_skeleton};
    use crate::spine::{SpineConfig, build_spine};
    use std::collections::BTreeMap;

    /// A starfish Spine over session frames `frames`.
    pub(crate) fn starfish_spine(frames: &[usize]) -> Spine {
        let creature = Creature::new(CreatureKind::Starfish, 1.0).unwrap();
        let skeletons: Vec<_> = frames
            .iter()
            .map(|&f| {
                truth_skeleton(
                    &creature.pose(f as f64 / 30.0),
                    f,
                    &TruthSkeletonOptions::default(),
                )
                .skeleton
            })
            .collect();
        build_spine(&skeletons, 30.0, "m", &SpineConfig::default())
            .unwrap()
            .spine
    }

    fn u16_at(b: &[u8], at: usize) -> u16 {
        u16::from_le_bytes([b[at], b[at + 1]])
    }
    fn f32_at(b: &[u8], at: usize) -> f32 {
        f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
    }

    /// Walk the parameter section by its offsets, as readers do: every
    /// `GROUP:NAME` with its type, dimensions and value bytes.
    fn walk(file: &[u8]) -> BTreeMap<String, (i8, Vec<u8>, Vec<u8>)> {
        let start = (file[0] as usize - 1) * BLOCK;
        assert_eq!(file[start + 1], KEY);
        assert_eq!(file[start + 3], PROCESSOR_INTEL);
        let end = start + file[start + 2] as usize * BLOCK;
        let mut groups = BTreeMap::new();
        let mut params = BTreeMap::new();
        let mut at = start + 4;
        while at < end && file[at] != 0 {
            let len = file[at] as usize;
            let id = file[at + 1] as i8;
            let name = String::from_utf8(file[at + 2..at + 2 + len].to_vec()).unwrap();
            let off_at = at + 2 + len;
            let next = off_at + u16_at(file, off_at) as usize;
            if id < 0 {
                groups.insert(-id, name);
            } else {
                let kind = file[off_at + 2] as i8;
                let nd = file[off_at + 3] as usize;
                let dims = file[off_at + 4..off_at + 4 + nd].to_vec();
                let size = dims.iter().map(|&d| d as usize).product::<usize>()
                    * (kind.unsigned_abs() as usize);
                let v = off_at + 4 + nd;
                let group = &groups[&id];
                params.insert(
                    format!("{group}:{name}"),
                    (kind, dims, file[v..v + size].to_vec()),
                );
            }
            assert!(next > at && next <= end, "offsets chain forward");
            at = next;
        }
        params
    }

    #[test]
    fn every_spine_node_is_a_named_float_marker_at_the_session_rate() {
        let spine = starfish_spine(&[3, 4, 5, 6, 7, 8]);
        let file = to_c3d(&spine).unwrap();
        assert_eq!(file.len() % BLOCK, 0, "whole 512-byte blocks");
        let markers = 5 * 15;
        // Header.
        assert_eq!((file[0], file[1]), (2, KEY));
        assert_eq!(u16_at(&file, 2) as usize, markers);
        assert_eq!(
            (u16_at(&file, 6), u16_at(&file, 8)),
            (4, 9),
            "frames 1-based"
        );
        assert!(f32_at(&file, 12) < 0.0, "negative scale: float data");
        assert_eq!(f32_at(&file, 20), 30.0);
        // Parameters.
        let p = walk(&file);
        for key in [
            "POINT:USED",
            "POINT:FRAMES",
            "POINT:DATA_START",
            "POINT:SCALE",
            "POINT:RATE",
            "POINT:UNITS",
            "POINT:LABELS",
            "POINT:DESCRIPTIONS",
            "ANALOG:USED",
            "ANALOG:RATE",
            "TRIAL:ACTUAL_START_FIELD",
            "TRIAL:ACTUAL_END_FIELD",
        ] {
            assert!(p.contains_key(key), "{key} in {:?}", p.keys());
        }
        assert_eq!(u16_at(&p["POINT:USED"].2, 0) as usize, markers);
        assert_eq!(u16_at(&p["POINT:FRAMES"].2, 0), 6);
        assert_eq!(p["POINT:UNITS"].2, b"m");
        let data_start = u16_at(&p["POINT:DATA_START"].2, 0);
        assert_eq!(data_start, u16_at(&file, 16), "header and POINT agree");
        let (kind, dims, labels) = &p["POINT:LABELS"];
        assert_eq!((*kind, dims.as_slice()), (-1, &[13u8, markers as u8][..]));
        assert_eq!(&labels[..13], b"LIMB00_NODE00");
        assert_eq!(&labels[13 * (markers - 1)..], b"LIMB04_NODE14");
        // Data: frame 6 (record 3), limb 4's tip.
        let record = 16 * markers;
        let at = (data_start as usize - 1) * BLOCK + 3 * record + 16 * (markers - 1);
        let tip = spine.poses[3].limbs[4].nodes[14];
        for (a, v) in tip.iter().enumerate() {
            assert!((f32_at(&file, at + 4 * a) as f64 - v).abs() < 1e-6);
        }
        let observed = spine.poses[3].limbs[4].observed;
        let expected = if observed {
            RESIDUAL_OBSERVED
        } else {
            RESIDUAL_INTERPOLATED
        };
        assert_eq!(f32_at(&file, at + 12), expected);
        assert!(file.len() >= (data_start as usize - 1) * BLOCK + 6 * record);
    }

    #[test]
    fn interpolated_nodes_are_modelled_points_and_missing_frames_invalid() {
        // Frame 2 has no pose: the C3D keeps uniform time with an invalid
        // record there.
        let mut spine = starfish_spine(&[0, 1, 3, 4, 5, 6]);
        spine.poses[1].limbs[2].observed = false;
        let file = to_c3d(&spine).unwrap();
        let p = walk(&file);
        assert_eq!(u16_at(&p["POINT:FRAMES"].2, 0), 7, "frames 0..=6");
        let markers = 75;
        let data = (u16_at(&file, 16) as usize - 1) * BLOCK;
        let fourth = |record: usize, marker: usize| {
            f32_at(&file, data + record * 16 * markers + 16 * marker + 12)
        };
        // Record 1 = frame 1: limb 2's nodes (markers 30..45) modelled.
        for m in 30..45 {
            assert_eq!(fourth(1, m), RESIDUAL_INTERPOLATED);
        }
        for m in 0..markers {
            assert_eq!(fourth(2, m), RESIDUAL_INVALID, "frame 2 has no pose");
        }
        assert!(fourth(3, 0) >= 0.0, "frame 3 has a pose");
    }

    #[test]
    fn more_than_255_markers_continue_in_labels2() {
        let mut spine = starfish_spine(&[0, 1, 2, 3, 4, 5]);
        // 5 limbs of 60 nodes: 300 markers.
        for l in &mut spine.limbs {
            l.samples = 60;
        }
        for pose in &mut spine.poses {
            for lp in &mut pose.limbs {
                let n = lp.nodes.clone();
                lp.nodes = (0..60).map(|i| n[i % n.len()]).collect();
                lp.frames = None;
            }
        }
        let file = to_c3d(&spine).unwrap();
        let p = walk(&file);
        assert_eq!(p["POINT:LABELS"].1[1], 255);
        assert_eq!(p["POINT:LABELS2"].1[1], 45);
        assert_eq!(p["POINT:DESCRIPTIONS2"].1[1], 45);
        assert_eq!(&p["POINT:LABELS2"].2[..13], b"LIMB04_NODE15");
    }

    #[test]
    fn a_spine_without_poses_or_beyond_16_bit_frames_is_refused() {
        let mut spine = starfish_spine(&[0, 1, 2, 3, 4, 5]);
        let mut late = spine.clone();
        late.poses[5].frame = 70_000;
        let err = to_c3d(&late).unwrap_err().to_string();
        assert!(err.contains("c3d export") && err.contains("65535"), "{err}");
        spine.poses.clear();
        let err = to_c3d(&spine).unwrap_err().to_string();
        assert!(err.contains("no poses"), "{err}");
    }
}
