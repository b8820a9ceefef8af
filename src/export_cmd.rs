//! `vocap articulate` and `vocap export`: argument parsing and reporting;
//! the articulation stage and the exports live in the library.

use anyhow::{Result, bail};
use clap::Args;
use std::path::{Path, PathBuf};
use vocap::articulate::{
    ArticulateConfig, Articulated, articulate as fit, read_articulated_json, write_articulated_json,
};
use vocap::spine::{Spine, read_spine_json};

#[derive(Args)]
pub struct ArticulateArgs {
    /// A `vocap process` output directory (holding spine.json).
    dir: PathBuf,
    /// Cost of one more joint, in squared Spine node spacings per frame:
    /// larger gives fewer, longer bones.
    #[arg(long, default_value_t = ArticulateConfig::default().joint_penalty)]
    joint_penalty: f64,
    /// Shortest bone, as a fraction of its limb's length.
    #[arg(long, default_value_t = ArticulateConfig::default().min_bone_length)]
    min_bone_length: f64,
}

#[derive(Args)]
pub struct ExportArgs {
    /// A `vocap process` output directory (holding articulated.json and
    /// spine.json).
    dir: PathBuf,
    /// Output format.
    #[arg(long, value_enum)]
    format: ExportFormat,
    /// Output file (default DIR/articulated.<ext>, DIR/spine.<ext> for the
    /// `*-nodes` formats).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Formats of `vocap export`.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ExportFormat {
    /// BioVision hierarchy of the articulated skeleton: a joint per bone,
    /// constant bone lengths, rotations per joint, root with translation.
    Bvh,
    /// BioVision hierarchy with a joint per Spine node following G.
    BvhNodes,
    /// OpenSim / Pose2Sim markers: every joint centre a named marker.
    Trc,
    /// OpenSim / Pose2Sim markers: every Spine node a named marker.
    TrcNodes,
    /// C3D (biomechanics binary markers): every joint centre a named marker.
    C3d,
    /// C3D: every Spine node a named marker, residual 0 where a limb was
    /// interpolated.
    C3dNodes,
    /// glTF 2.0 binary (.glb): the articulated skeleton as a node tree with
    /// rotation animation.
    Gltf,
    /// glTF 2.0 binary (.glb): a node per Spine node following G, animated.
    GltfNodes,
}

impl ExportFormat {
    fn nodes(self) -> bool {
        matches!(
            self,
            ExportFormat::BvhNodes
                | ExportFormat::TrcNodes
                | ExportFormat::C3dNodes
                | ExportFormat::GltfNodes
        )
    }

    fn extension(self) -> &'static str {
        match self {
            ExportFormat::Bvh | ExportFormat::BvhNodes => "bvh",
            ExportFormat::Trc | ExportFormat::TrcNodes => "trc",
            ExportFormat::C3d | ExportFormat::C3dNodes => "c3d",
            ExportFormat::Gltf | ExportFormat::GltfNodes => "glb",
        }
    }
}

/// The Spine of a processed directory, with a clear error if it has none.
fn load_spine(dir: &Path) -> Result<Spine> {
    let path = dir.join("spine.json");
    if !path.is_file() {
        bail!(
            "{} has no spine.json: run `vocap process SESSION --out {}` first",
            dir.display(),
            dir.display()
        );
    }
    Ok(read_spine_json(&path)?)
}

/// The articulated skeleton of a processed directory: its
/// articulated.json, or, where there is none (a directory written before,
/// or by `vocap capture`), one fitted from its spine.json with the default
/// settings.
fn load_articulated(dir: &Path) -> Result<Articulated> {
    let path = dir.join("articulated.json");
    if path.is_file() {
        return Ok(read_articulated_json(&path)?);
    }
    let spine = load_spine(dir)?;
    tracing::info!(
        "{} has no articulated.json: fitting one from spine.json with the default settings (`vocap articulate {}` writes it)",
        dir.display(),
        dir.display()
    );
    Ok(fit(&spine, &ArticulateConfig::default())?.articulated)
}

pub fn articulate(args: &ArticulateArgs, quiet: bool) -> Result<()> {
    let spine = load_spine(&args.dir)?;
    let config = ArticulateConfig {
        joint_penalty: args.joint_penalty,
        min_bone_length: args.min_bone_length,
    };
    let start = std::time::Instant::now();
    let out = fit(&spine, &config)?;
    let path = args.dir.join("articulated.json");
    write_articulated_json(&path, &out.articulated)?;
    if !quiet {
        let r = &out.report;
        println!(
            "wrote {} ({} bones: {} hinge, {} ball joints; {} frames, mean residual {:.4} {}; {:.2} s)",
            path.display(),
            r.bones - 1,
            r.hinges,
            r.balls,
            out.articulated.frames.len(),
            r.mean_residual,
            out.articulated.units,
            start.elapsed().as_secs_f64()
        );
        for w in &r.warnings {
            println!("  warning: {w}");
        }
    }
    Ok(())
}

pub fn export(args: ExportArgs, quiet: bool) -> Result<()> {
    let ext = args.format.extension();
    let stem = if args.format.nodes() {
        "spine"
    } else {
        "articulated"
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.dir.join(format!("{stem}.{ext}")));
    let file_name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| format!("{stem}.{ext}"));
    let (bytes, what) = if args.format.nodes() {
        let spine = load_spine(&args.dir)?;
        let bytes = match args.format {
            ExportFormat::BvhNodes => vocap::export::bvh::to_bvh(&spine)?.into_bytes(),
            ExportFormat::TrcNodes => vocap::export::trc::to_trc(&spine, &file_name)?.into_bytes(),
            ExportFormat::C3dNodes => vocap::export::c3d::to_c3d(&spine)?,
            _ => vocap::export::gltf::to_glb(&spine)?,
        };
        let what = format!(
            "{} limbs, {} frames",
            spine.limbs.len(),
            spine.frame_indices.len()
        );
        (bytes, what)
    } else {
        let art = load_articulated(&args.dir)?;
        let markers = || vocap::export::MarkerSet::of_articulated(&art);
        let bytes = match args.format {
            ExportFormat::Bvh => {
                vocap::export::articulated_bvh::articulated_to_bvh(&art)?.into_bytes()
            }
            ExportFormat::Trc => {
                vocap::export::trc::markers_to_trc(&markers(), &file_name)?.into_bytes()
            }
            ExportFormat::C3d => vocap::export::c3d::markers_to_c3d(&markers())?,
            _ => vocap::export::articulated_gltf::articulated_to_glb(&art)?,
        };
        let what = format!("{} bones, {} frames", art.bones.len() - 1, art.frames.len());
        (bytes, what)
    };
    vocap::export::write_export(&out, &bytes)?;
    if !quiet {
        println!("wrote {} ({what})", out.display());
    }
    Ok(())
}
