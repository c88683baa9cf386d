//! How figures and pages name a model value and in which unit they show it: one table keyed by
//! the value's TOML path (`bearing.gamma`), SI in every data file, display units here.

/// (TOML path, a reader's name, display unit, factor from SI to it).
const FIELDS: &[(&str, &str, &str, f64)] = &[
    ("bearing.gamma", "radial clearance γ", "μm", 1e6),
    (
        "bearing.k_b",
        "Hertz contact stiffness k_b",
        "GN/m^1.5",
        1e-9,
    ),
    ("bearing.N_b", "balls N_b", "", 1.0),
    ("bearing.R_o", "outer race radius R_o", "mm", 1e3),
    ("bearing.R_i", "inner race radius R_i", "mm", 1e3),
    ("bearing.r_b", "ball radius r_b", "mm", 1e3),
    ("rotor.m_p", "disk mass m_p", "kg", 1.0),
    ("rotor.m_L", "left journal mass m_L", "kg", 1.0),
    ("rotor.m_R", "right journal mass m_R", "kg", 1.0),
    ("rotor.k", "shaft stiffness k", "MN/m", 1e-6),
    ("rotor.c_p", "disk damping c_p", "N·s/m", 1.0),
    ("rotor.c_b", "bearing damping c_b", "N·s/m", 1.0),
    ("rotor.e", "mass eccentricity e", "mm", 1e3),
    ("environment.g", "gravity g", "m/s²", 1.0),
];

/// A value's display: its name, unit ("" for a count) and the factor from SI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Display {
    pub name: &'static str,
    pub unit: &'static str,
    pub factor: f64,
}

impl Display {
    /// "radial clearance γ (μm)", or the name alone for a count.
    pub fn axis_title(&self) -> String {
        if self.unit.is_empty() {
            self.name.to_string()
        } else {
            format!("{} ({})", self.name, self.unit)
        }
    }

    /// `si` in display units with the unit: "10 μm".
    pub fn value(&self, si: f64) -> String {
        let v = number(si * self.factor);
        if self.unit.is_empty() {
            v
        } else {
            format!("{v} {}", self.unit)
        }
    }
}

/// The display of the value at TOML path `section.key`, if the table has it.
pub fn display(path: &str) -> Option<Display> {
    FIELDS
        .iter()
        .find(|f| f.0 == path)
        .map(|&(_, name, unit, factor)| Display { name, unit, factor })
}

/// A number as a reader writes it: up to six significant digits, no trailing zeros, no
/// exponent between 1e-4 and 1e9.
pub fn number(x: f64) -> String {
    significant(x, 6)
}

/// `number` with at most `sig` significant digits (a colour bar's ticks take 3).
pub fn significant(x: f64, sig: i32) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if !(1e-4..1e9).contains(&a) {
        return format!("{x:.*e}", (sig - 1).max(0) as usize).replace('e', "×10^");
    }
    let digits = (sig - 1 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::config::{Config, PARAMS};

    #[test]
    fn every_value_a_map_can_vary_and_every_config_value_has_a_display() {
        for (key, section, _) in PARAMS {
            assert!(
                display(&format!("{section}.{key}")).is_some(),
                "{section}.{key}"
            );
        }
        let v = serde_json::to_value(Config::preset()).unwrap();
        for (section, fields) in v.as_object().unwrap() {
            for key in fields.as_object().unwrap().keys() {
                assert!(
                    display(&format!("{section}.{key}")).is_some(),
                    "{section}.{key}"
                );
            }
        }
        let g = display("bearing.gamma").unwrap();
        assert_eq!(g.axis_title(), "radial clearance γ (μm)");
        assert_eq!(g.value(4e-5), "40 μm");
        assert_eq!(display("bearing.N_b").unwrap().axis_title(), "balls N_b");
    }

    #[test]
    fn numbers_read_as_a_person_writes_them() {
        assert_eq!(number(1e-5 * 1e6), "10");
        assert_eq!(number(459.2), "459.2");
        assert_eq!(number(-0.03), "-0.03");
        assert_eq!(number(3.6e7), "36000000");
        assert_eq!(number(2.5e-6), "2.50000×10^-6");
        assert_eq!(number(0.0), "0");
        assert_eq!(significant(18.59531, 3), "18.6");
        assert_eq!(significant(0.0264952, 3), "0.0265");
    }
}
