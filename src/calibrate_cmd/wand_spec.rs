//! The wand's description on the command line: `--markers sized|equal`
//! and `--wand POSITIONS` (the markers' positions along the rod) of `vocap
//! synth --calibration wand` and `vocap calibrate wand`.

use clap::ValueEnum;
use vocap::calib::MarkerKind;

/// How the wand's two markers can be told apart (`--markers`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Markers {
    /// Markers of different sizes (the larger is marker A); the size is a
    /// hint, checked against the geometry.
    Sized,
    /// Two equal markers (Argus / easyWand style): identities come from
    /// continuity within each camera and epipolar geometry between them.
    Equal,
}

impl Markers {
    pub fn kind(self) -> MarkerKind {
        match self {
            Markers::Sized => MarkerKind::Ordered,
            Markers::Equal => MarkerKind::Equal,
        }
    }
}

/// A wand from `--wand`: its markers' positions along the rod.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WandSpec {
    /// Distance between the end markers, session units.
    pub length: f64,
    /// A three-marker wand's middle marker: its distance from the first
    /// end marker (the first position given), session units.
    pub middle: Option<f64>,
}

impl WandSpec {
    /// The middle marker's place along the rod from the first end, as a
    /// fraction of the ends' distance.
    pub fn middle_fraction(&self) -> Option<f64> {
        self.middle.map(|m| m / self.length)
    }
}

/// Parse `--wand P0,P1[,P2]`: the markers' positions along the rod,
/// session units, in order from marker 0 (e.g. `0,0.15,0.5`: a 0.5 m
/// three-marker wand whose middle marker is 0.15 from the first end; two
/// positions are a two-marker wand of their distance).
pub fn parse_wand(text: &str) -> Result<WandSpec, String> {
    let positions: Vec<f64> = text
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("`{}` is not a position along the rod (a number)", s.trim()))
        })
        .collect::<Result<_, _>>()?;
    if !(2..=3).contains(&positions.len()) {
        return Err(format!(
            "`{text}`: give the positions of two or three markers along the rod, \
             e.g. 0,0.5 or 0,0.15,0.5"
        ));
    }
    if positions.windows(2).any(|w| w[1] <= w[0]) {
        return Err(format!(
            "`{text}`: the positions must increase from one end of the rod to the other"
        ));
    }
    let first = positions[0];
    Ok(WandSpec {
        length: positions[positions.len() - 1] - first,
        middle: (positions.len() == 3).then(|| positions[1] - first),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wand_positions_give_the_length_and_the_middle_marker() {
        let three = parse_wand("0,0.15,0.5").unwrap();
        assert_eq!(three.length, 0.5);
        assert_eq!(three.middle, Some(0.15));
        assert!((three.middle_fraction().unwrap() - 0.3).abs() < 1e-12);
        let shifted = parse_wand("0.1, 0.35, 0.6").unwrap();
        assert!((shifted.length - 0.5).abs() < 1e-12);
        assert!((shifted.middle.unwrap() - 0.25).abs() < 1e-12);
        let two = parse_wand("0,0.3").unwrap();
        assert_eq!((two.length, two.middle), (0.3, None));
    }

    #[test]
    fn bad_wand_positions_are_refused_with_the_reason() {
        assert!(
            parse_wand("0")
                .unwrap_err()
                .contains("two or three markers")
        );
        assert!(
            parse_wand("0,0.1,0.2,0.3")
                .unwrap_err()
                .contains("two or three")
        );
        assert!(parse_wand("0,0.3,0.2").unwrap_err().contains("increase"));
        assert!(parse_wand("0,x").unwrap_err().contains("`x`"));
    }
}
