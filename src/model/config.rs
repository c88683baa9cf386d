//! Model configuration: the embedded JIS6306 preset, partial overrides from a TOML file, and the
//! physical validation that turns a bad value into an error naming its field.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The default preset, embedded so that `gpusweep --speeds …` needs no file.
pub const DEFAULT_TOML: &str = include_str!("../../configs/jis6306.toml");

/// Largest ball count the kernels' fixed-size ball tables hold.
pub const MAX_BALLS: u32 = 64;

/// Bearing geometry and contact law (paper Table 1, eq. 10).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Bearing {
    /// Outer race, m (only the ratio R_i/(R_o+R_i) enters the model).
    #[serde(rename = "R_o")]
    pub r_o: f64,
    /// Inner race, m.
    #[serde(rename = "R_i")]
    pub r_i: f64,
    /// Ball radius, m (informational: not in eqs. 11–13).
    pub r_b: f64,
    /// Number of balls.
    #[serde(rename = "N_b")]
    pub n_b: u32,
    /// Radial clearance γ, m.
    pub gamma: f64,
    /// Hertz contact stiffness, N/m^1.5.
    pub k_b: f64,
}

/// Rotor masses, shaft and damping (Chen Guo's model, the paper's ref. [1]).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rotor {
    /// Disk mass, kg.
    pub m_p: f64,
    /// Rotor mass at the left bearing, kg.
    #[serde(rename = "m_L")]
    pub m_l: f64,
    /// Rotor mass at the right bearing, kg.
    #[serde(rename = "m_R")]
    pub m_r: f64,
    /// Shaft stiffness, N/m.
    pub k: f64,
    /// Damping at the disk, N·s/m.
    pub c_p: f64,
    /// Damping at each bearing, N·s/m.
    pub c_b: f64,
    /// Mass eccentricity of the disk, m.
    pub e: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Environment {
    /// Gravity, m/s², acting in −y.
    pub g: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub bearing: Bearing,
    pub rotor: Rotor,
    pub environment: Environment,
}

/// The physical range of each value (SI), so that a typo of a few orders of magnitude is refused
/// before a run instead of failing every instance after it. The ranges are wide: from a
/// miniature spindle bearing to a large rolling mill's, and every value of the literature this
/// model comes from lies inside them with margins of 10³ and more.
pub const PLAUSIBLE: &[(&str, f64, f64, &str)] = &[
    // Race and ball radii: 0.1 mm (a miniature bearing) to 5 m (the largest slewing rings).
    ("bearing.R_o", 1e-4, 5.0, "m"),
    ("bearing.R_i", 1e-4, 5.0, "m"),
    ("bearing.r_b", 1e-5, 1.0, "m"),
    // Radial clearance: positive, and besides this bound at most MAX_CLEARANCE_PER_RADIUS of R_i.
    ("bearing.gamma", 1e-12, 1e-1, "m"),
    // Hertz constant of a ball contact (N/m^1.5): steel balls of 1 mm to 100 mm lie within
    // 10⁸..10¹¹ (Harris); the paper's is 1.334·10¹⁰.
    ("bearing.k_b", 1e5, 1e14, "N/m^1.5"),
    // Masses: 1 g to 10⁵ kg (a turbine-generator rotor).
    ("rotor.m_p", 1e-3, 1e5, "kg"),
    ("rotor.m_L", 1e-3, 1e5, "kg"),
    ("rotor.m_R", 1e-3, 1e5, "kg"),
    // Shaft stiffness: a flexible test rig's 10² N/m to a stiff spindle's 10¹⁰ and beyond.
    ("rotor.k", 1.0, 1e13, "N/m"),
    ("rotor.c_p", 0.0, 1e9, "N s/m"),
    ("rotor.c_b", 0.0, 1e9, "N s/m"),
    // Mass eccentricity: up to 10 cm.
    ("rotor.e", 0.0, 0.1, "m"),
    // Gravity: up to 100 g either way (a centrifuge test), or none.
    ("environment.g", -1e3, 1e3, "m/s^2"),
];

/// Largest radial clearance as a share of the inner race radius: the model linearises the race
/// geometry around a centred shaft, which holds for a clearance far below the radii (the paper's
/// is 1.2·10⁻⁴ of R_i).
pub const MAX_CLEARANCE_PER_RADIUS: f64 = 1e-2;

/// Largest config file read: the preset with every comment is about 5 kB.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

impl Config {
    /// The embedded JIS6306 preset.
    pub fn preset() -> Config {
        Self::from_overrides("<embedded preset>", "").expect("embedded preset is valid")
    }

    /// Loads a config file whose keys override the preset.
    pub fn load(path: &Path) -> Result<Config> {
        let cannot = |why: String| Error::arg("--config", format!("{}: {why}", path.display()));
        use crate::files::{Links, read_limited};
        let bytes =
            read_limited(path, Links::Follow, MAX_CONFIG_BYTES).map_err(|e| match e.kind() {
                std::io::ErrorKind::NotFound => cannot("no such file".into()),
                _ => cannot(e.to_string()),
            })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            cannot(format!(
                "not a TOML text file (invalid UTF-8 at byte {})",
                e.utf8_error().valid_up_to()
            ))
        })?;
        Self::from_overrides(&path.display().to_string(), &text)
    }

    /// Parses `text` as a (possibly partial) TOML override of the preset and validates the result.
    pub fn from_overrides(source_name: &str, text: &str) -> Result<Config> {
        // The message with the line and column (from 1) where the parser stopped.
        let syntax = |name: &str, text: &str, e: toml::de::Error| {
            let at = e.span().map_or(String::new(), |sp| {
                let before = &text[..sp.start.min(text.len())];
                let line = before.matches('\n').count() + 1;
                let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
                format!("line {line}, column {col}: ")
            });
            Error::ConfigSyntax {
                source_name: name.to_string(),
                msg: format!("{at}{}", e.message().trim_end()),
            }
        };
        let mut base: toml::Table = DEFAULT_TOML
            .parse()
            .map_err(|e| syntax("<embedded preset>", DEFAULT_TOML, e))?;
        let user: toml::Table = text.parse().map_err(|e| syntax(source_name, text, e))?;
        for (section, value) in user {
            let Some(base_section) = base.get_mut(&section).and_then(|v| v.as_table_mut()) else {
                return Err(Error::field(
                    &section,
                    "unknown section (expected bearing, rotor or environment)",
                ));
            };
            let Some(table) = value.as_table() else {
                return Err(Error::field(&section, "must be a table, e.g. [rotor]"));
            };
            for (key, v) in table {
                if !base_section.contains_key(key) {
                    let known: Vec<&str> = base_section.keys().map(|k| k.as_str()).collect();
                    return Err(Error::field(
                        format!("{section}.{key}"),
                        format!("unknown field (known: {})", known.join(", ")),
                    ));
                }
                let name = format!("{section}.{key}");
                let value = match (&base_section[key], v) {
                    (toml::Value::Float(_), toml::Value::Float(x)) => toml::Value::Float(*x),
                    // `m_p = 32` means 32.0 kg.
                    (toml::Value::Float(_), toml::Value::Integer(i)) => {
                        toml::Value::Float(*i as f64)
                    }
                    (toml::Value::Integer(_), toml::Value::Integer(i)) => {
                        if *i < 0 || *i > u32::MAX as i64 {
                            return Err(Error::field(
                                name,
                                format!("must be a non-negative whole number, got {i}"),
                            ));
                        }
                        toml::Value::Integer(*i)
                    }
                    (toml::Value::Integer(_), other) => {
                        return Err(Error::field(
                            name,
                            format!("must be a whole number, got {other}"),
                        ));
                    }
                    (_, other) => {
                        return Err(Error::field(name, format!("must be a number, got {other}")));
                    }
                };
                base_section.insert(key.clone(), value);
            }
        }
        // Type errors (a string where a number belongs, 8.5 balls) surface here; report the field.
        let cfg: Config = toml::Value::Table(base)
            .try_into()
            .map_err(|e: toml::de::Error| Error::ConfigSyntax {
                source_name: source_name.to_string(),
                msg: e.message().trim_end().to_string(),
            })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Rejects values that make no physical sense, naming the field.
    pub fn validate(&self) -> Result<()> {
        let b = &self.bearing;
        let r = &self.rotor;
        let positive = [
            ("bearing.R_o", b.r_o),
            ("bearing.R_i", b.r_i),
            ("bearing.r_b", b.r_b),
            ("bearing.gamma", b.gamma),
            ("bearing.k_b", b.k_b),
            ("rotor.m_p", r.m_p),
            ("rotor.m_L", r.m_l),
            ("rotor.m_R", r.m_r),
            ("rotor.k", r.k),
        ];
        let non_negative = [("rotor.c_p", r.c_p), ("rotor.c_b", r.c_b), ("rotor.e", r.e)];
        let finite = [("environment.g", self.environment.g)];
        for (name, v) in positive.iter().chain(&non_negative).chain(&finite) {
            if !v.is_finite() {
                return Err(Error::field(
                    *name,
                    format!("must be a finite number, got {v}"),
                ));
            }
        }
        for (name, v) in positive {
            if v <= 0.0 {
                return Err(Error::field(name, format!("must be > 0, got {v}")));
            }
        }
        for (name, v) in non_negative {
            if v < 0.0 {
                return Err(Error::field(name, format!("must be >= 0, got {v}")));
            }
        }
        if b.n_b == 0 || b.n_b > MAX_BALLS {
            return Err(Error::field(
                "bearing.N_b",
                format!("must be 1..={MAX_BALLS}, got {}", b.n_b),
            ));
        }
        for (name, v, lo, hi, unit) in self.bounded() {
            if !(lo..=hi).contains(&v) {
                return Err(Error::field(
                    name,
                    format!(
                        "{v} {unit} is outside the physical range {lo:e}..={hi:e} {unit} this \
                            model accepts (PLAUSIBLE in src/model/config.rs says why)"
                    ),
                ));
            }
        }
        if b.r_i >= b.r_o {
            return Err(Error::field(
                "bearing.R_i",
                format!(
                    "the inner race radius ({} m) must be below the outer race radius R_o ({} m)",
                    b.r_i, b.r_o
                ),
            ));
        }
        if b.gamma > b.r_i * MAX_CLEARANCE_PER_RADIUS {
            return Err(Error::field(
                "bearing.gamma",
                format!(
                    "a radial clearance of {} m is not far below the race radius R_i = {} m: the \
                        model holds for a clearance up to {} of it ({} m)",
                    b.gamma,
                    b.r_i,
                    MAX_CLEARANCE_PER_RADIUS,
                    b.r_i * MAX_CLEARANCE_PER_RADIUS
                ),
            ));
        }
        Ok(())
    }

    /// Every bounded value with its field name, bounds and unit (`PLAUSIBLE`).
    fn bounded(&self) -> Vec<(&'static str, f64, f64, f64, &'static str)> {
        PLAUSIBLE
            .iter()
            .map(|&(name, lo, hi, unit)| {
                let v = match name {
                    "bearing.R_o" => self.bearing.r_o,
                    "bearing.R_i" => self.bearing.r_i,
                    "bearing.r_b" => self.bearing.r_b,
                    "bearing.gamma" => self.bearing.gamma,
                    "bearing.k_b" => self.bearing.k_b,
                    "rotor.m_p" => self.rotor.m_p,
                    "rotor.m_L" => self.rotor.m_l,
                    "rotor.m_R" => self.rotor.m_r,
                    "rotor.k" => self.rotor.k,
                    "rotor.c_p" => self.rotor.c_p,
                    "rotor.c_b" => self.rotor.c_b,
                    "rotor.e" => self.rotor.e,
                    "environment.g" => self.environment.g,
                    _ => unreachable!("PLAUSIBLE names a field of Config: {name}"),
                };
                (name, v, lo, hi, unit)
            })
            .collect()
    }

    /// Cage-to-shaft speed ratio ω_c/ω = R_i/(R_o + R_i) (paper eq. 5).
    pub fn cage_ratio(&self) -> f64 {
        self.bearing.r_i / (self.bearing.r_o + self.bearing.r_i)
    }

    /// The values the equations use, flattened: what one instance carries.
    pub fn params(&self) -> ModelParams {
        let (b, r) = (&self.bearing, &self.rotor);
        ModelParams {
            m_p: r.m_p,
            m_l: r.m_l,
            m_r: r.m_r,
            k: r.k,
            c_p: r.c_p,
            c_b: r.c_b,
            e: r.e,
            gamma: b.gamma,
            k_b: b.k_b,
            g: self.environment.g,
            cage_ratio: self.cage_ratio(),
            n_b: b.n_b,
            r_b: b.r_b,
        }
    }
}

/// The numeric config keys an ensemble can vary per instance: (key, section, column name with
/// its SI unit, as in every CSV header).
pub const PARAMS: [(&str, &str, &str); 13] = [
    ("m_p", "rotor", "m_p_kg"),
    ("m_L", "rotor", "m_L_kg"),
    ("m_R", "rotor", "m_R_kg"),
    ("k", "rotor", "k_N_m"),
    ("c_p", "rotor", "c_p_N_s_m"),
    ("c_b", "rotor", "c_b_N_s_m"),
    ("e", "rotor", "e_m"),
    ("gamma", "bearing", "gamma_m"),
    ("k_b", "bearing", "k_b_N_m1_5"),
    ("N_b", "bearing", "N_b"),
    ("R_o", "bearing", "R_o_m"),
    ("R_i", "bearing", "R_i_m"),
    ("g", "environment", "g_m_s2"),
];

impl Config {
    /// The field a parameter key names (all but N_b, the one integer).
    fn field_mut(&mut self, key: &str) -> Option<&mut f64> {
        let (b, r) = (&mut self.bearing, &mut self.rotor);
        Some(match key {
            "m_p" => &mut r.m_p,
            "m_L" => &mut r.m_l,
            "m_R" => &mut r.m_r,
            "k" => &mut r.k,
            "c_p" => &mut r.c_p,
            "c_b" => &mut r.c_b,
            "e" => &mut r.e,
            "gamma" => &mut b.gamma,
            "k_b" => &mut b.k_b,
            "R_o" => &mut b.r_o,
            "R_i" => &mut b.r_i,
            "g" => &mut self.environment.g,
            _ => return None,
        })
    }

    /// This config with parameter `key` set to `v`, validated like a config file's value (the
    /// error names `section.key`).
    pub fn with_value(&self, key: &str, v: f64) -> Result<Config> {
        let (_, section, _) = PARAMS.iter().find(|p| p.0 == key).ok_or_else(|| {
            let known: Vec<&str> = PARAMS.iter().map(|p| p.0).collect();
            Error::field(
                key,
                format!(
                    "not a numeric model parameter (known: {})",
                    known.join(", ")
                ),
            )
        })?;
        let mut c = self.clone();
        if key == "N_b" {
            if v.fract() != 0.0 || !(0.0..=u32::MAX as f64).contains(&v) {
                return Err(Error::field(
                    format!("{section}.{key}"),
                    format!("must be a whole number, got {v}"),
                ));
            }
            c.bearing.n_b = v as u32;
        } else {
            *c.field_mut(key).expect("listed in PARAMS") = v;
        }
        c.validate()?;
        Ok(c)
    }
}

/// The model values of one instance (SI): a config with its informational fields dropped and the
/// race radii reduced to the cage ratio, small enough to travel with every instance, so that any
/// of them can vary across an ensemble.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ModelParams {
    /// Disk mass, kg.
    pub m_p: f64,
    /// Rotor masses at the left and right bearings, kg.
    pub m_l: f64,
    pub m_r: f64,
    /// Shaft stiffness, N/m.
    pub k: f64,
    /// Damping at the disk and at each bearing, N·s/m.
    pub c_p: f64,
    pub c_b: f64,
    /// Mass eccentricity, m.
    pub e: f64,
    /// Radial clearance, m.
    pub gamma: f64,
    /// Hertz contact stiffness, N/m^1.5.
    pub k_b: f64,
    /// Gravity, m/s².
    pub g: f64,
    /// ω_c/ω = R_i/(R_o + R_i).
    pub cage_ratio: f64,
    /// Number of balls.
    pub n_b: u32,
    /// Ball radius, m: not in the equations; it bounds the Hertz regime they hold in (see
    /// analysis::summary::in_model_range).
    pub r_b: f64,
}

impl ModelParams {
    /// What the phase and ball tables depend on: instances that share it can share tables.
    pub fn table_key(&self) -> (u64, u32) {
        (self.cage_ratio.to_bits(), self.n_b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preset_matches_model_md() {
        let c = Config::preset();
        assert_eq!(c.bearing.n_b, 8);
        assert_eq!(c.rotor.m_p, 32.1);
        assert_eq!(c.bearing.k_b, 13.34e9);
        // MODEL.md: ω_c = 0.385577 ω, VC frequency 3.084615 ω.
        assert!((c.cage_ratio() - 0.385577).abs() < 1e-6);
        assert!((8.0 * c.cage_ratio() - 3.084615).abs() < 1e-6);
    }

    #[test]
    fn partial_override_changes_only_named_keys() {
        let c = Config::from_overrides("t", "[rotor]\ne = 1e-5\n").unwrap();
        assert_eq!(c.rotor.e, 1e-5);
        assert_eq!(c.rotor.m_p, Config::preset().rotor.m_p);
    }

    fn err(text: &str) -> String {
        Config::from_overrides("t.toml", text)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bad_values_name_their_field() {
        assert!(err("[rotor]\nm_p = -1.0").contains("rotor.m_p"));
        assert!(err("[rotor]\nk = 0.0").contains("rotor.k"));
        assert!(err("[bearing]\nN_b = 0").contains("bearing.N_b"));
        assert!(err("[bearing]\ngamma = 0.0").contains("bearing.gamma"));
        assert!(err("[bearing]\ngamma = -1e-6").contains("bearing.gamma"));
        assert!(err("[rotor]\nc_p = nan").contains("rotor.c_p"));
        assert!(err("[environment]\ng = inf").contains("environment.g"));
        assert!(err("[rotor]\nmass = 3.0").contains("rotor.mass"));
        assert!(err("[shaft]\nk = 3.0").contains("shaft"));
        assert!(err("[rotor]\nm_p = \"heavy\"").contains("m_p"));
        assert!(err("[bearing]\nN_b = 8.5").contains("bearing.N_b"));
        assert!(err("[bearing]\nN_b = -3").contains("bearing.N_b"));
        assert!(err("[rotor\nm_p = 1").contains("t.toml"));
        assert!(err("rotor = 3").contains("rotor"));
        // An integer is accepted where a float is expected.
        assert_eq!(
            Config::from_overrides("t", "[rotor]\nm_p = 32")
                .unwrap()
                .rotor
                .m_p,
            32.0
        );
    }
}
