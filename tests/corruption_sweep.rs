//! A corruption sweep over every reader of vocap's files (FORMATS.md):
//! `session.toml`, `calibration.toml`, `timestamps.csv`, the rig TOML,
//! PNG and JPEG frames, PLY meshes. From one valid file each, a few
//! hundred variants are made at test time (truncations, bit flips, every
//! number replaced by NaN, infinities, 1e300, huge counts) and read
//! through the library's own entry points: none may panic, abort or hang,
//! and every refusal names the file. The committed corpus
//! (`fixtures/corpus/<reader>/`: the inputs that once crashed, hung or
//! were accepted silently) replays through the same entry points.

mod common;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use vocap::live::rig::RigConfig;
use vocap::session::{Calibration, Session, SessionManifest, Timestamps};
use vocap::surface::ply::{encode_ply, parse_ply};

/// xorshift64*: the variants are the same on every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Values a hostile or broken file puts where a number belongs.
const HOSTILE: [&str; 10] = [
    "nan",
    "inf",
    "-inf",
    "1e300",
    "-1e300",
    "1e-320",
    "18446744073709551616",
    "4294967296",
    "-1",
    "0",
];

/// Byte ranges of the numbers in `text` (digit runs with sign, point and
/// exponent).
fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        if text[i].is_ascii_digit() {
            let mut start = i;
            if start > 0 && text[start - 1] == b'-' {
                start -= 1;
            }
            while i < text.len() && (text[i].is_ascii_alphanumeric() || b".+-".contains(&text[i])) {
                i += 1;
            }
            out.push((start, i));
        } else {
            i += 1;
        }
    }
    out
}

/// About `n` variants of `seed`: truncations, bit flips, bytes set to
/// 0xff or 0, and, for text, numbers replaced by [`HOSTILE`] values.
fn variants(seed: &[u8], text: bool, n: usize, rng: &mut Rng) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let quarter = n / 4;
    for k in 0..quarter {
        out.push(seed[..seed.len() * k / quarter].to_vec());
    }
    for _ in 0..quarter {
        let mut v = seed.to_vec();
        let i = rng.below(v.len());
        v[i] ^= 1 << rng.below(8);
        out.push(v);
    }
    for k in 0..quarter {
        let mut v = seed.to_vec();
        let i = rng.below(v.len());
        let len = 1 + rng.below(8);
        let end = (i + len).min(v.len());
        v[i..end].fill(if k % 2 == 0 { 0xff } else { 0 });
        out.push(v);
    }
    if text {
        let spans = numbers(seed);
        for k in 0..n - 3 * quarter {
            let (a, b) = spans[rng.below(spans.len())];
            let value = HOSTILE[k % HOSTILE.len()];
            out.push([&seed[..a], value.as_bytes(), &seed[b..]].concat());
        }
    }
    out
}

/// A reader's entry point on a file's bytes: `Err` holds its message.
type Reader = fn(&[u8]) -> Result<(), String>;

/// Tally of one reader's sweep.
#[derive(Debug, Default)]
struct Tally {
    variants: usize,
    accepted: usize,
    refused: usize,
    panics: Vec<String>,
    unnamed: Vec<String>,
}

/// Read every input through `read` (`Err`: the reader's message, which
/// must hold `name`), counting panics.
fn sweep(
    reader: &str,
    name: &str,
    inputs: impl IntoIterator<Item = Vec<u8>>,
    read: impl Fn(&[u8]) -> Result<(), String>,
) -> Tally {
    let mut t = Tally::default();
    for (k, input) in inputs.into_iter().enumerate() {
        t.variants += 1;
        match catch_unwind(AssertUnwindSafe(|| read(&input))) {
            Ok(Ok(())) => t.accepted += 1,
            Ok(Err(message)) => {
                t.refused += 1;
                if !message.contains(name) {
                    t.unnamed.push(format!("variant {k}: {message}"));
                }
            }
            Err(_) => t.panics.push(format!("variant {k}")),
        }
    }
    eprintln!(
        "{reader}: {} variants, {} panics, {} refused ({} without the file name), {} accepted",
        t.variants,
        t.panics.len(),
        t.refused,
        t.unnamed.len(),
        t.accepted
    );
    t
}

fn check(reader: &str, t: &Tally) {
    assert!(t.panics.is_empty(), "{reader}: panics on {:?}", t.panics);
    assert!(t.unnamed.is_empty(), "{reader}: {:?}", t.unnamed);
}

/// One small synthetic session (4 cameras, 160x120, one frame), made once.
fn session() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &DIR.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("s");
        common::vocap_ok(&[
            "synth",
            "--creature",
            "starfish",
            "--cameras",
            "4",
            "--size",
            "160x120",
            "--frames",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ]);
        (tmp, dir)
    })
    .1
}

fn manifest_reader(bytes: &[u8]) -> Result<(), String> {
    let text = String::from_utf8_lossy(bytes);
    SessionManifest::from_toml_str(&text, Path::new("sweep/session.toml"))
        .map(drop)
        .map_err(|e| e.to_string())
}

fn calibration_reader(bytes: &[u8]) -> Result<(), String> {
    let text = String::from_utf8_lossy(bytes);
    Calibration::from_toml_str(&text, Path::new("sweep/calibration.toml"))
        .map(drop)
        .map_err(|e| e.to_string())
}

fn timestamps_reader(bytes: &[u8]) -> Result<(), String> {
    let text = String::from_utf8_lossy(bytes);
    Timestamps::parse(
        &text,
        Path::new("sweep/timestamps.csv"),
        &["cam00", "cam01"],
    )
    .map(drop)
    .map_err(|e| e.to_string())
}

fn rig_reader(bytes: &[u8]) -> Result<(), String> {
    let text = String::from_utf8_lossy(bytes);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/laptop.toml");
    RigConfig::from_toml_str(&text, &path)
        .map(drop)
        .map_err(|e| e.to_string())
}

fn ply_reader(bytes: &[u8]) -> Result<(), String> {
    parse_ply(bytes, Path::new("sweep/mesh.ply"))
        .map(drop)
        .map_err(|e| e.to_string())
}

/// Write `bytes` as camera cam00's frame 0 (`ext`: png or jpg) of a copy
/// of the session, open it and load every frame.
fn frame_reader(ext: &str) -> impl Fn(&[u8]) -> Result<(), String> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    copy_dir(session(), &dir);
    std::fs::remove_file(dir.join("frames/cam00/000000.png")).unwrap();
    let frame = dir.join(format!("frames/cam00/000000.{ext}"));
    move |bytes: &[u8]| {
        let _keep = &tmp;
        std::fs::write(&frame, bytes).unwrap();
        let s = Session::open(&dir).map_err(|e| e.to_string())?;
        for c in 0..s.camera_count() {
            s.load_frame(c, 0).map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

fn seed_ply() -> Vec<u8> {
    use vocap::geometry::{Mesh, Point3};
    let v = [
        (0.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (0.0, 0.0, 1.0),
    ];
    let mesh = Mesh::new(
        v.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect(),
        vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
    );
    encode_ply(&mesh)
}

const ASCII_PLY: &str = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\n\
    property float y\nproperty float z\nelement face 4\nproperty list uchar int vertex_indices\n\
    end_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n";

const TIMESTAMPS: &str = "camera,frame,timestamp_ns,sequence\ncam00,0,1000,7\ncam01,0,1100,3\n\
    cam00,1,34000,8\ncam01,1,34100,4\ncam00,2,67000,9\ncam01,2,67100,\n";

#[test]
fn no_reader_panics_on_a_corrupted_file_and_every_refusal_names_it() {
    let mut rng = Rng(0x5eed);
    let root = session();
    let read = |name: &str| std::fs::read(root.join(name)).unwrap();
    let rig =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/laptop.toml")).unwrap();
    let frame = read("frames/cam00/000000.png");
    let jpeg = {
        let mut out = std::io::Cursor::new(Vec::new());
        image::load_from_memory(&frame)
            .unwrap()
            .to_rgb8()
            .write_to(&mut out, image::ImageFormat::Jpeg)
            .unwrap();
        out.into_inner()
    };
    let mut tallies = Vec::new();
    let manifest = read("session.toml");
    let t = sweep(
        "session.toml",
        "sweep/session.toml",
        variants(&manifest, true, 300, &mut rng),
        manifest_reader,
    );
    tallies.push(("session.toml", t));
    let cal = read("calibration.toml");
    let t = sweep(
        "calibration.toml",
        "sweep/calibration.toml",
        variants(&cal, true, 300, &mut rng),
        calibration_reader,
    );
    tallies.push(("calibration.toml", t));
    let t = sweep(
        "timestamps.csv",
        "sweep/timestamps.csv",
        variants(TIMESTAMPS.as_bytes(), true, 300, &mut rng),
        timestamps_reader,
    );
    tallies.push(("timestamps.csv", t));
    let t = sweep(
        "rig TOML",
        "laptop",
        variants(&rig, true, 300, &mut rng),
        rig_reader,
    );
    tallies.push(("rig TOML", t));
    let t = sweep(
        "PNG frame",
        "000000.png",
        variants(&frame, false, 200, &mut rng),
        frame_reader("png"),
    );
    tallies.push(("PNG frame", t));
    let t = sweep(
        "JPEG frame",
        "000000.jpg",
        variants(&jpeg, false, 200, &mut rng),
        frame_reader("jpg"),
    );
    tallies.push(("JPEG frame", t));
    let mut plys = variants(&seed_ply(), false, 150, &mut rng);
    plys.extend(variants(ASCII_PLY.as_bytes(), true, 150, &mut rng));
    let t = sweep("PLY", "sweep/mesh.ply", plys, ply_reader);
    tallies.push(("PLY", t));
    for (reader, t) in &tallies {
        check(reader, t);
        assert!(t.refused > 0, "{reader}: no variant was refused: {t:?}");
    }
}

#[test]
fn the_committed_corpus_replays_without_a_panic_and_names_its_files() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/corpus");
    let readers: [(&str, &str, Reader); 4] = [
        ("session", "sweep/session.toml", manifest_reader),
        ("calibration", "sweep/calibration.toml", calibration_reader),
        ("timestamps", "sweep/timestamps.csv", timestamps_reader),
        ("ply", "sweep/mesh.ply", ply_reader),
    ];
    let mut files = 0;
    for (dir, name, read) in readers {
        let mut inputs: Vec<PathBuf> = std::fs::read_dir(corpus.join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        inputs.sort();
        files += inputs.len();
        let t = sweep(
            &format!("corpus/{dir}"),
            name,
            inputs.iter().map(|p| std::fs::read(p).unwrap()),
            read,
        );
        check(dir, &t);
    }
    assert!(files >= 8, "{files} corpus files");
}
