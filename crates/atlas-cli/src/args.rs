//! Argument types and their parsers: directions (`POLAR,AZIMUTH` in degrees), texture
//! coordinates (`U,V`), light lists (`all` or `0,5,9`).

use btf_core::Spherical;
use glam::Vec2;

/// Two comma-separated finite numbers.
fn pair(s: &str, what: &str) -> Result<(f32, f32), String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [a, b] = parts[..] else {
        return Err(format!("expected {what}, got '{s}'"));
    };
    let num = |x: &str| {
        x.parse::<f32>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("'{x}' is not a finite number (expected {what})"))
    };
    Ok((num(a)?, num(b)?))
}

/// A direction given as `POLAR,AZIMUTH` in degrees.
pub fn direction(s: &str) -> Result<Spherical, String> {
    let (polar, azimuth) = pair(s, "POLAR,AZIMUTH in degrees, e.g. 30,45")?;
    Ok(Spherical::from_deg(polar, azimuth))
}

/// A texture coordinate given as `U,V`.
pub fn uv(s: &str) -> Result<Vec2, String> {
    let (u, v) = pair(s, "U,V, e.g. 0.25,0.5")?;
    Ok(Vec2::new(u, v))
}

/// Which light slices to produce.
#[derive(Clone, Debug, PartialEq)]
pub enum Lights {
    /// Every light of the layout.
    All,
    /// These indices.
    Some(Vec<u32>),
}

impl Lights {
    /// The indices, checked against a layout of `count` lights.
    pub fn resolve(&self, count: usize) -> anyhow::Result<Vec<u32>> {
        match self {
            Lights::All => Ok((0..count as u32).collect()),
            Lights::Some(list) => {
                if let Some(bad) = list.iter().find(|&&l| l as usize >= count) {
                    anyhow::bail!(
                        "--lights: index {bad} is out of range (the light layout has {count} directions, 0..={})",
                        count - 1
                    );
                }
                let mut v = list.clone();
                v.sort_unstable();
                v.dedup();
                Ok(v)
            }
        }
    }
}

/// `all` or a comma-separated list of indices.
pub fn lights(s: &str) -> Result<Lights, String> {
    if s == "all" {
        return Ok(Lights::All);
    }
    s.split(',')
        .map(|x| {
            x.trim()
                .parse::<u32>()
                .map_err(|_| format!("'{x}' is not a light index (expected 'all' or e.g. 0,5,9)"))
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Lights::Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsers() {
        assert!((direction("30, 45").unwrap().polar_deg() - 30.0).abs() < 1e-5);
        assert!(direction("30").is_err());
        assert!(direction("30,nan").is_err());
        assert!(direction("30,45,1").is_err());
        assert_eq!(uv("0.5,1e6").unwrap(), Vec2::new(0.5, 1e6));
        assert_eq!(lights("all").unwrap(), Lights::All);
        assert_eq!(lights("9,0,5").unwrap().resolve(81).unwrap(), vec![0, 5, 9]);
        assert!(lights("0,x").is_err());
        assert!(lights("0,81").unwrap().resolve(81).is_err());
    }
}
