//! The units of every parameter and output, defined once.
//!
//! Each unit has two spellings of the same thing: `name`, in the unit syntax of Modelica and
//! FMI (`N.m`, `kg.m2`, `um`: plain ASCII, which hosts parse), and `symbol`, the typeset form
//! for people (`N·m`, `kg·m²`, `µm`) used by the CLI listing, plot labels and the docs. A
//! value is always stored in the SI unit; a display unit is a factor away
//! (display value = factor · SI value).

/// A unit that a parameter or an output is stored in (SI), with the display units it may be
/// shown and typed in.
#[derive(Debug)]
pub struct Unit {
    /// Modelica/FMI spelling, e.g. `N.m`.
    pub name: &'static str,
    /// Typeset spelling, e.g. `N·m`.
    pub symbol: &'static str,
    /// Exponents of the SI base units kg, m, s and rad.
    pub exponents: [i32; 4],
    pub display: &'static [DisplayUnit],
}

/// A unit a quantity is shown in: display value = `factor` · SI value.
#[derive(Debug)]
pub struct DisplayUnit {
    pub name: &'static str,
    pub symbol: &'static str,
    pub factor: f64,
    /// Display value → SI value, written so that a typed value converts exactly as a
    /// person would compute it: `2.5 mm` is 2.5 / 1000 (the nearest double to 0.0025, which
    /// 2.5 · 1e-3 is not), `1500 rpm` is 1500 π / 30 and `20 deg` is `20f64.to_radians()`.
    pub to_si: fn(f64) -> f64,
}

impl Unit {
    /// The display unit called `name` (Modelica spelling or symbol).
    pub(crate) fn display_unit(&self, name: &str) -> Option<&'static DisplayUnit> {
        self.display
            .iter()
            .find(|d| d.name == name || d.symbol == name)
    }

    /// `value` written in `unit` (this unit or one of its display units, in either
    /// spelling) as an SI value, or `None` if `unit` is neither.
    pub(crate) fn to_si(&self, value: f64, unit: &str) -> Option<f64> {
        if unit == self.name || unit == self.symbol {
            return Some(value);
        }
        self.display_unit(unit).map(|d| (d.to_si)(value))
    }
}

const fn display(
    name: &'static str,
    symbol: &'static str,
    factor: f64,
    to_si: fn(f64) -> f64,
) -> DisplayUnit {
    DisplayUnit {
        name,
        symbol,
        factor,
        to_si,
    }
}

/// 180/π: radians to degrees (the same constant as `f64::to_degrees`).
const DEG_PER_RAD: f64 = 57.295_779_513_082_32;

pub(crate) static SECOND: Unit = Unit {
    name: "s",
    symbol: "s",
    exponents: [0, 0, 1, 0],
    display: &[display("ms", "ms", 1e3, |x| x / 1e3)],
};
pub(crate) static METRE: Unit = Unit {
    name: "m",
    symbol: "m",
    exponents: [0, 1, 0, 0],
    display: &[
        display("mm", "mm", 1e3, |x| x / 1e3),
        display("um", "µm", 1e6, |x| x / 1e6),
    ],
};
pub(crate) static METRE_PER_SECOND: Unit = Unit {
    name: "m/s",
    symbol: "m/s",
    exponents: [0, 1, -1, 0],
    display: &[display("mm/s", "mm/s", 1e3, |x| x / 1e3)],
};
pub(crate) static RADIAN: Unit = Unit {
    name: "rad",
    symbol: "rad",
    exponents: [0, 0, 0, 1],
    display: &[
        display("deg", "deg", DEG_PER_RAD, f64::to_radians),
        display("urad", "µrad", 1e6, |x| x / 1e6),
    ],
};
pub(crate) static RADIAN_PER_SECOND: Unit = Unit {
    name: "rad/s",
    symbol: "rad/s",
    exponents: [0, 0, -1, 1],
    display: &[display(
        "rpm",
        "rpm",
        30.0 / std::f64::consts::PI,
        rpm_to_rad_s,
    )],
};
pub(crate) static RADIAN_PER_SECOND2: Unit = Unit {
    name: "rad/s2",
    symbol: "rad/s²",
    exponents: [0, 0, -2, 1],
    display: &[],
};
pub(crate) static METRE_PER_SECOND2: Unit = Unit {
    name: "m/s2",
    symbol: "m/s²",
    exponents: [0, 1, -2, 0],
    display: &[],
};
pub(crate) static NEWTON: Unit = Unit {
    name: "N",
    symbol: "N",
    exponents: [1, 1, -2, 0],
    display: &[display("kN", "kN", 1e-3, |x| x * 1e3)],
};
pub(crate) static NEWTON_METRE: Unit = Unit {
    name: "N.m",
    symbol: "N·m",
    exponents: [1, 2, -2, 0],
    display: &[],
};
pub(crate) static NEWTON_SECOND_PER_METRE: Unit = Unit {
    name: "N.s/m",
    symbol: "N·s/m",
    exponents: [1, 0, -1, 0],
    display: &[],
};
pub(crate) static HERTZ: Unit = Unit {
    name: "Hz",
    symbol: "Hz",
    exponents: [0, 0, -1, 0],
    display: &[display("kHz", "kHz", 1e-3, |x| x * 1e3)],
};
pub(crate) static NEWTON_PER_METRE: Unit = Unit {
    name: "N/m",
    symbol: "N/m",
    exponents: [1, 0, -2, 0],
    display: &[display("N/um", "N/µm", 1e-6, |x| x * 1e6)],
};
pub(crate) static PASCAL: Unit = Unit {
    name: "Pa",
    symbol: "Pa",
    exponents: [1, -1, -2, 0],
    display: &[display("GPa", "GPa", 1e-9, |x| x * 1e9)],
};
pub(crate) static KILOGRAM: Unit = Unit {
    name: "kg",
    symbol: "kg",
    exponents: [1, 0, 0, 0],
    display: &[display("g", "g", 1e3, |x| x / 1e3)],
};
pub(crate) static KILOGRAM_METRE2: Unit = Unit {
    name: "kg.m2",
    symbol: "kg·m²",
    exponents: [1, 2, 0, 0],
    display: &[],
};
pub(crate) static KILOGRAM_PER_METRE3: Unit = Unit {
    name: "kg/m3",
    symbol: "kg/m³",
    exponents: [1, -3, 0, 0],
    display: &[],
};
pub(crate) static JOULE: Unit = Unit {
    name: "J",
    symbol: "J",
    exponents: [1, 2, -2, 0],
    display: &[display("mJ", "mJ", 1e3, |x| x / 1e3)],
};
pub(crate) static WATT: Unit = Unit {
    name: "W",
    symbol: "W",
    exponents: [1, 2, -3, 0],
    display: &[],
};

/// Every unit, for the FMU's `UnitDefinitions` and the docs.
pub static ALL: &[&Unit] = &[
    &SECOND,
    &METRE,
    &METRE_PER_SECOND,
    &RADIAN,
    &RADIAN_PER_SECOND,
    &RADIAN_PER_SECOND2,
    &METRE_PER_SECOND2,
    &NEWTON,
    &NEWTON_METRE,
    &NEWTON_PER_METRE,
    &NEWTON_SECOND_PER_METRE,
    &HERTZ,
    &PASCAL,
    &KILOGRAM,
    &KILOGRAM_METRE2,
    &KILOGRAM_PER_METRE3,
    &JOULE,
    &WATT,
];

/// rpm → rad/s: n π / 30, the one conversion used wherever a speed is typed in rpm (CLI
/// options, sweeps, parameter files), so that the same number gives the same bits.
pub const fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * std::f64::consts::PI / 30.0
}

/// rad/s → rpm: Ω · 30 / π.
pub const fn rad_s_to_rpm(omega: f64) -> f64 {
    omega * 30.0 / std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_display_units_belong_to_one_unit() {
        let mut seen = std::collections::BTreeSet::new();
        for u in ALL {
            assert!(seen.insert(u.name), "unit {} twice", u.name);
            for d in u.display {
                assert!(seen.insert(d.name), "display unit {} twice", d.name);
                assert!(d.factor.is_finite() && d.factor > 0.0);
            }
        }
    }

    #[test]
    fn conversions_read_either_spelling() {
        assert_eq!(METRE.to_si(100.0, "um"), Some(1e-4));
        assert_eq!(METRE.to_si(100.0, "µm"), Some(1e-4));
        assert_eq!(METRE.to_si(2.5, "mm"), Some(2.5e-3));
        assert_eq!(NEWTON_METRE.to_si(3.0, "N·m"), Some(3.0));
        assert_eq!(PASCAL.to_si(207.0, "GPa"), Some(207e9));
        assert_eq!(METRE.to_si(1.0, "rpm"), None);
        assert_eq!(
            RADIAN_PER_SECOND.to_si(1500.0, "rpm"),
            Some(1500.0 * std::f64::consts::PI / 30.0)
        );
        assert_eq!(RADIAN.to_si(20.0, "deg"), Some(20f64.to_radians()));
        // Display factors and conversions agree.
        for u in ALL {
            for d in u.display {
                let back = d.factor * (d.to_si)(7.0);
                assert!((back - 7.0).abs() < 1e-12, "{}: {back}", d.name);
            }
        }
    }
}
