//! Reading `calibration.toml`: TOML text -> [`toml::Table`] -> validated
//! [`Calibration`], each error naming file, table and key.

use super::{Calibration, CalibrationError, CalibrationMetadata};
use crate::geometry::{Camera, LensModel, RigidTransform, Vector3};
use nalgebra::Matrix3;
use std::collections::HashMap;
use std::path::Path;
use toml::{Table, Value};

/// Keys a camera table may hold; anything else is warned about and ignored.
const CAMERA_KEYS: [&str; 7] = [
    "name",
    "size",
    "matrix",
    "distortions",
    "rotation",
    "translation",
    "fisheye",
];

/// The largest magnitude of a focal length, skew or principal point
/// coordinate, pixels: far beyond any lens (a focal length of 1e300
/// overflows every projection), so a larger one is a typo or corruption.
const MAX_PIXELS: f64 = 1e7;

/// The largest magnitude of a distortion coefficient.
const MAX_DISTORTION: f64 = 1e6;

/// The largest magnitude of a Rodrigues rotation component, radians (a
/// rotation needs at most pi; far beyond, the rotation loses its digits).
const MAX_ROTATION: f64 = 1e3;

/// The 1-based line holding byte offset `offset` of `text`.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The numeric index of a camera table name `cam_N`, `None` for any other
/// name.
pub(super) fn camera_table_index(key: &str) -> Option<u64> {
    let digits = key.strip_prefix("cam_")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// `"1 value"`, `"3 values"`.
fn plural(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// TOML type name of a value, for messages.
fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a datetime",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

/// Where in the file a value lives: file and table, for error messages.
struct Ctx<'a> {
    path: &'a Path,
    table: &'a str,
}

impl Ctx<'_> {
    fn get<'t>(&self, t: &'t Table, key: &str) -> Result<&'t Value, CalibrationError> {
        t.get(key).ok_or_else(|| CalibrationError::MissingKey {
            path: self.path.to_path_buf(),
            table: self.table.to_string(),
            key: key.to_string(),
        })
    }

    fn wrong_type(&self, key: &str, expected: &'static str, v: &Value) -> CalibrationError {
        CalibrationError::WrongType {
            path: self.path.to_path_buf(),
            table: self.table.to_string(),
            key: key.to_string(),
            expected,
            found: type_name(v),
        }
    }

    fn wrong_shape(&self, key: &str, expected: String, found: String) -> CalibrationError {
        CalibrationError::WrongShape {
            path: self.path.to_path_buf(),
            table: self.table.to_string(),
            key: key.to_string(),
            expected,
            found,
        }
    }

    /// A finite number, integer or float.
    fn number(&self, key: &str, v: &Value) -> Result<f64, CalibrationError> {
        let x = match v {
            Value::Integer(i) => *i as f64,
            Value::Float(f) => *f,
            other => return Err(self.wrong_type(key, "a number", other)),
        };
        if !x.is_finite() {
            return Err(CalibrationError::NonFinite {
                path: self.path.to_path_buf(),
                table: self.table.to_string(),
                key: key.to_string(),
                value: x,
            });
        }
        Ok(x)
    }

    fn array<'v>(&self, key: &str, v: &'v Value) -> Result<&'v [Value], CalibrationError> {
        match v {
            Value::Array(a) => Ok(a),
            other => Err(self.wrong_type(key, "an array of numbers", other)),
        }
    }

    /// An array of exactly `N` finite numbers.
    fn numbers<const N: usize>(&self, key: &str, v: &Value) -> Result<[f64; N], CalibrationError> {
        let a = self.array(key, v)?;
        if a.len() != N {
            return Err(self.wrong_shape(key, format!("{N} numbers"), plural(a.len(), "value")));
        }
        let mut out = [0.0; N];
        for (i, x) in a.iter().enumerate() {
            out[i] = self.number(&format!("{key}[{i}]"), x)?;
        }
        Ok(out)
    }

    /// An array of any length of finite numbers.
    fn number_list(&self, key: &str, v: &Value) -> Result<Vec<f64>, CalibrationError> {
        self.array(key, v)?
            .iter()
            .enumerate()
            .map(|(i, x)| self.number(&format!("{key}[{i}]"), x))
            .collect()
    }

    fn non_positive(&self, key: &str, problem: &'static str, value: f64) -> CalibrationError {
        CalibrationError::NonPositive {
            path: self.path.to_path_buf(),
            table: self.table.to_string(),
            key: key.to_string(),
            problem,
            value,
        }
    }

    /// Refuse a value of `values` (the elements of `key`) beyond
    /// `bound` in magnitude.
    fn within(&self, key: &str, values: &[f64], bound: f64) -> Result<(), CalibrationError> {
        match values.iter().position(|x| x.abs() > bound) {
            Some(i) => Err(CalibrationError::OutOfRange {
                path: self.path.to_path_buf(),
                table: self.table.to_string(),
                key: format!("{key}[{i}]"),
                bound,
                value: values[i],
            }),
            None => Ok(()),
        }
    }

    fn boolean(&self, key: &str, v: &Value) -> Result<bool, CalibrationError> {
        v.as_bool()
            .ok_or_else(|| self.wrong_type(key, "a boolean", v))
    }

    /// `size = [w, h]`: positive whole numbers of pixels.
    fn size(&self, v: &Value) -> Result<(u32, u32), CalibrationError> {
        let [w, h] = self.numbers::<2>("size", v)?;
        let check = |i: usize, x: f64| {
            if x <= 0.0 || x.fract() != 0.0 || x > u32::MAX as f64 {
                Err(self.non_positive(
                    &format!("size[{i}]"),
                    "must be a positive whole number of pixels",
                    x,
                ))
            } else {
                Ok(x as u32)
            }
        };
        Ok((check(0, w)?, check(1, h)?))
    }

    /// `matrix = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]`.
    fn matrix(&self, v: &Value) -> Result<Matrix3<f64>, CalibrationError> {
        let rows = match v {
            Value::Array(a) => a,
            other => return Err(self.wrong_type("matrix", "a 3x3 array of numbers", other)),
        };
        if rows.len() != 3 {
            return Err(self.wrong_shape(
                "matrix",
                "3 rows of 3 numbers".into(),
                plural(rows.len(), "row"),
            ));
        }
        let mut m = Matrix3::zeros();
        for (r, row) in rows.iter().enumerate() {
            let key = format!("matrix[{r}]");
            let row = match row {
                Value::Array(a) => a,
                other => return Err(self.wrong_type(&key, "a row of 3 numbers", other)),
            };
            if row.len() != 3 {
                return Err(self.wrong_shape(
                    "matrix",
                    "3 rows of 3 numbers".into(),
                    format!("{} in row {r}", plural(row.len(), "number")),
                ));
            }
            for (c, x) in row.iter().enumerate() {
                m[(r, c)] = self.number(&format!("matrix[{r}][{c}]"), x)?;
            }
        }
        if m[(1, 0)] != 0.0 || m[(2, 0)] != 0.0 || m[(2, 1)] != 0.0 || m[(2, 2)] != 1.0 {
            return Err(self.wrong_shape(
                "matrix",
                "a camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]]".into(),
                format!(
                    "[{}, {}, ...] in row 1 and [{}, {}, {}] in row 2",
                    m[(1, 0)],
                    m[(1, 1)],
                    m[(2, 0)],
                    m[(2, 1)],
                    m[(2, 2)]
                ),
            ));
        }
        for (i, key) in [(0, "matrix[0][0]"), (1, "matrix[1][1]")] {
            if m[(i, i)] <= 0.0 {
                return Err(self.non_positive(key, "focal length must be positive", m[(i, i)]));
            }
        }
        for r in 0..2 {
            let row = [m[(r, 0)], m[(r, 1)], m[(r, 2)]];
            self.within(&format!("matrix[{r}]"), &row, MAX_PIXELS)?;
        }
        Ok(m)
    }

    fn name(&self, v: &Value) -> Result<String, CalibrationError> {
        let name = v
            .as_str()
            .ok_or_else(|| self.wrong_type("name", "a string", v))?;
        crate::session::valid_camera_name(name).map_err(|problem| {
            CalibrationError::InvalidName {
                path: self.path.to_path_buf(),
                table: self.table.to_string(),
                name: name.to_string(),
                problem,
            }
        })?;
        Ok(name.to_string())
    }

    fn camera(&self, t: &Table) -> Result<Camera, CalibrationError> {
        for key in t.keys() {
            if !CAMERA_KEYS.contains(&key.as_str()) {
                tracing::warn!(
                    file = %self.path.display(),
                    "[{}] key `{key}` is not part of the anipose format; ignored",
                    self.table
                );
            }
        }
        let name = self.name(self.get(t, "name")?)?;
        let (width, height) = self.size(self.get(t, "size")?)?;
        let matrix = self.matrix(self.get(t, "matrix")?)?;
        let fisheye = match t.get("fisheye") {
            Some(v) => self.boolean("fisheye", v)?,
            None => false,
        };
        let d = self.number_list("distortions", self.get(t, "distortions")?)?;
        self.within("distortions", &d, MAX_DISTORTION)?;
        let lens = match (fisheye, d.len()) {
            (false, 5) => LensModel::Pinhole {
                coefficients: [d[0], d[1], d[2], d[3], d[4]],
            },
            (true, 4) => LensModel::Fisheye {
                coefficients: [d[0], d[1], d[2], d[3]],
            },
            (fisheye, found) => {
                return Err(CalibrationError::DistortionCount {
                    path: self.path.to_path_buf(),
                    table: self.table.to_string(),
                    found,
                    fisheye,
                });
            }
        };
        let rotation = self.numbers::<3>("rotation", self.get(t, "rotation")?)?;
        self.within("rotation", &rotation, MAX_ROTATION)?;
        let translation = self.numbers::<3>("translation", self.get(t, "translation")?)?;
        self.within("translation", &translation, crate::session::MAX_COORDINATE)?;
        Ok(Camera {
            name,
            width,
            height,
            matrix,
            lens,
            pose: RigidTransform::from_rodrigues(
                Vector3::from(rotation),
                Vector3::from(translation),
            ),
        })
    }

    fn metadata(&self, t: &Table) -> Result<CalibrationMetadata, CalibrationError> {
        let mut meta = CalibrationMetadata::default();
        for (key, v) in t {
            match key.as_str() {
                "adjusted" => meta.adjusted = Some(self.boolean(key, v)?),
                "error" => meta.error = Some(self.number(key, v)?),
                _ => {
                    meta.extra.insert(key.clone(), v.clone());
                }
            }
        }
        Ok(meta)
    }
}

/// Parse and validate calibration text (see [`Calibration::from_toml_str`]).
pub(super) fn parse(text: &str, path: &Path) -> Result<Calibration, CalibrationError> {
    let table: Table = text
        .parse()
        .map_err(|e: toml::de::Error| CalibrationError::Syntax {
            path: path.to_path_buf(),
            line: e.span().map(|s| line_of(text, s.start)),
            message: e.message().trim().to_string(),
        })?;
    let mut tables: Vec<(u64, &str, &Table)> = Vec::new();
    let mut metadata = CalibrationMetadata::default();
    for (key, value) in &table {
        let ctx = Ctx { path, table: key };
        if key == "metadata" {
            let t = value
                .as_table()
                .ok_or_else(|| ctx.wrong_type("metadata", "a table", value))?;
            metadata = ctx.metadata(t)?;
            continue;
        }
        match (camera_table_index(key), value) {
            (Some(i), Value::Table(t)) => tables.push((i, key, t)),
            _ => {
                return Err(CalibrationError::UnexpectedTable {
                    path: path.to_path_buf(),
                    key: key.clone(),
                });
            }
        }
    }
    if tables.is_empty() {
        return Err(CalibrationError::NoCameras {
            path: path.to_path_buf(),
        });
    }
    tables.sort_by_key(|&(i, _, _)| i);
    if let Some(w) = tables.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(CalibrationError::DuplicateIndex {
            path: path.to_path_buf(),
            table: w[0].1.to_string(),
            other: w[1].1.to_string(),
        });
    }
    let mut cameras = Vec::with_capacity(tables.len());
    let mut seen: HashMap<String, &str> = HashMap::new();
    for (_, key, t) in tables {
        let camera = Ctx { path, table: key }.camera(t)?;
        if let Some(first) = seen.insert(camera.name.clone(), key) {
            return Err(CalibrationError::DuplicateName {
                path: path.to_path_buf(),
                table: first.to_string(),
                other: key.to_string(),
                name: camera.name,
            });
        }
        cameras.push(camera);
    }
    Ok(Calibration { cameras, metadata })
}
