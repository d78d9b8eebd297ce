use super::*;

fn build(p: &Params) -> (Geometry, MeshStiffness) {
    let g = Geometry::new(p).unwrap();
    let m = MeshStiffness::new(p, &g).unwrap();
    (g, m)
}

fn with_bores(pinion: f64, gear: f64) -> Params {
    Params {
        design: crate::params::Design {
            bore_diameter_pinion: pinion,
            bore_diameter_gear: gear,
            ..Params::default().design
        },
        ..Params::default()
    }
}

/// Exact elastic torsion of an annular disc (face width b) clamped at r_i and loaded by the
/// torque F r_b at r_o, as a compliance along the line of action: r_b²/(4πGb)(1/r_i² − 1/r_o²).
fn disc_torsion(r_b: f64, r_i: f64, r_o: f64, g: f64, b: f64) -> f64 {
    r_b * r_b / (4.0 * PI * g * b) * (1.0 / (r_i * r_i) - 1.0 / (r_o * r_o))
}

/// Midpoint average of `at` over n points.
fn numeric_mean(m: &MeshStiffness, n: usize) -> f64 {
    (0..n)
        .map(|j| m.at((j as f64 + 0.5) / n as f64))
        .sum::<f64>()
        / n as f64
}

#[test]
fn pe_equals_iso_tooth_pair_plus_body_torsion() {
    // Independent check of the whole potential-energy chain. Sainsot's body term is fitted to
    // FE bodies clamped at the bore, so it contains the elastic torsion of the disc between
    // bore and root; ISO 6336 c′ is the single-pair stiffness of solid discs without that
    // hub torsion. Removing the exact annulus torsion from the largest PE pair compliance
    // must leave ISO's c′ b, whatever the bore. Band ±10 %: ISO method B is a fit to
    // Weber/Schmidt-type results, and the PE variants (root-segment model, u_f reference)
    // move the pair stiffness by a few per cent.
    for (bp, bg) in [
        (10e-3, 15e-3),
        (20e-3, 30e-3),
        (30e-3, 45e-3),
        (40e-3, 60e-3),
    ] {
        let p = with_bores(bp, bg);
        let (g, m) = build(&p);
        let pe = m.potential_energy().unwrap();
        let gm = Material::from_params(&p).shear_modulus();
        let torsion = disc_torsion(g.r_bp, bp / 2.0, g.r_fp, gm, g.face_width)
            + disc_torsion(g.r_bg, bg / 2.0, g.r_fg, gm, g.face_width);
        let tooth_pair = 1.0 / (1.0 / pe.max_pair - torsion);
        let iso = iso6336_mesh_stiffness(&g, p.design.youngs_modulus, None).unwrap();
        let rel = tooth_pair / iso.single_pair - 1.0;
        assert!(
            rel.abs() < 0.10,
            "bores {bp}/{bg}: PE pair without body torsion {tooth_pair:.4e} vs ISO c′b {:.4e}",
            iso.single_pair
        );
    }
}

#[test]
fn pe_reaches_the_literature_band_when_body_torsion_is_small() {
    // The potential-energy models of the literature (Yang & Lin, Tian, Chaari, with Sainsot's
    // fillet foundation) lead one to expect k_single ≈ 1.2e8, k_double ≈ 2.1e8,
    // mean ≈ 1.8e8 N/m for this pair (quoted with bores of 10/15 mm). With a body whose
    // torsion is small against the teeth (bores 30/45 mm: h_fi ≈ 2) the PE curve must land
    // within ±15 % of them (the spread among published PE variants). These are the default
    // bores (the paper treats the bodies as rigid). With thin 10/15 mm bores it does not:
    // see `thin_bores_soften_the_pe_figures`.
    assert_eq!(
        (
            Params::default().design.bore_diameter_pinion,
            Params::default().design.bore_diameter_gear
        ),
        (30e-3, 45e-3)
    );
    let (_, m) = build(&with_bores(30e-3, 45e-3));
    for (name, got, want) in [
        ("single", m.single_zone_mean(), 1.2e8),
        ("double", m.double_zone_mean(), 2.1e8),
        ("mean", m.mean(), 1.8e8),
    ] {
        assert!(
            (got / want - 1.0).abs() < 0.15,
            "{name}: {got:.4e} vs {want:.1e}"
        );
    }
}

#[test]
fn thin_bores_soften_the_pe_figures() {
    // With 10/15 mm bores the disc torsion (≈ 7.9e-9 m/N) exceeds the tooth pair compliance
    // (≈ 7.5e-9 m/N), so the curve sits about 45 % below the literature figures of
    // `pe_reaches_the_literature_band_when_body_torsion_is_small`. Each figure must follow
    // from the ISO tooth pair plus the torsion within 10 %.
    let p = with_bores(10e-3, 15e-3);
    let (g, m) = build(&p);
    let gm = Material::from_params(&p).shear_modulus();
    let torsion = disc_torsion(g.r_bp, 5e-3, g.r_fp, gm, g.face_width)
        + disc_torsion(g.r_bg, 7.5e-3, g.r_fg, gm, g.face_width);
    let iso = iso6336_mesh_stiffness(&g, p.design.youngs_modulus, None).unwrap();
    let predicted_single = 1.0 / (1.0 / iso.single_pair + torsion);
    let single = m.single_zone_mean();
    assert!(
        (single / predicted_single - 1.0).abs() < 0.10,
        "{single:.4e} vs {predicted_single:.4e}"
    );
    assert!(single < 0.75 * 1.2e8, "single-zone mean {single:.4e}");
    assert!(m.mean() < 0.75 * 1.8e8, "mean {:.4e}", m.mean());
    // The mean is the contact-ratio weighting of the zone means.
    let beta = g.contact_ratio - 1.0;
    let weighted = beta * m.double_zone_mean() + (1.0 - beta) * m.single_zone_mean();
    assert!((m.mean() / weighted - 1.0).abs() < 1e-12);
    assert!(m.double_zone_mean() > 1.5 * m.single_zone_mean());
}

#[test]
fn tabulated_curve_matches_the_direct_evaluation() {
    let p = Params::default();
    let (g, m) = build(&p);
    let pair = m.tooth_pair().unwrap();
    let kp = |phi: f64| pair.stiffness(g.contact_position(phi));
    let beta = g.contact_ratio - 1.0;
    let mut worst = 0.0f64;
    for j in 0..5000 {
        // Offsets chosen to fall between the table nodes.
        let phi = (j as f64 + 0.37) / 5000.0;
        let direct = if phi < beta {
            kp(phi) + kp(phi + 1.0)
        } else {
            kp(phi)
        };
        worst = worst.max((m.at(phi) / direct - 1.0).abs());
    }
    assert!(worst < 1e-8, "interpolation error {worst:e}");
}

#[test]
fn curve_is_continuous_in_zones_and_jumps_exactly_at_switches() {
    let (g, m) = build(&Params::default());
    let beta = g.contact_ratio - 1.0;
    assert_eq!(m.switch_phases(), &[0.0, beta]);
    let pe = *m.potential_energy().unwrap();
    // Continuity: a tiny step inside a zone changes k by a tiny amount.
    let d = 1e-9;
    for j in 1..200 {
        let phi = j as f64 / 200.0;
        if (phi - beta).abs() < 2.0 * d {
            continue;
        }
        let jump = (m.at(phi + d) - m.at(phi)).abs() / m.at(phi);
        assert!(jump < 1e-6, "step at φ = {phi}: {jump:e}");
    }
    // Drop at ε − 1: the departing pair's stiffness at E.
    let before = m.at(beta - 1e-13);
    let after = m.at(beta);
    assert!(((before - after) / pe.exit_pair - 1.0).abs() < 1e-6);
    let pair = m.tooth_pair().unwrap();
    assert!((after / pair.stiffness(g.contact_position(beta)) - 1.0).abs() < 1e-12);
    // Rise at 0 (= 1): the entering pair's stiffness at A.
    let end = m.at(1.0 - 1e-13);
    let start = m.at(0.0);
    assert!(((start - end) / pe.entry_pair - 1.0).abs() < 1e-6);
}

#[test]
fn mean_is_the_average_of_at() {
    let (_, m) = build(&Params::default());
    let avg = numeric_mean(&m, 1_000_000);
    assert!((avg / m.mean() - 1.0).abs() < 1e-6, "{avg} vs {}", m.mean());
    assert!(m.min() <= m.single_zone_mean() && m.max() >= m.double_zone_mean());
}

#[test]
fn phase_is_wrapped_and_odd_phases_do_not_panic() {
    let (_, m) = build(&Params::default());
    for phi in [0.1, 0.5, 0.9] {
        assert_eq!(m.at(phi + 1.0), m.at(phi));
        assert!((m.at(phi - 3.0) / m.at(phi) - 1.0).abs() < 1e-12);
    }
    assert_eq!(m.at(-1e-20), m.at(0.0));
    for phi in [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e300] {
        let _ = m.at(phi); // any value, but no panic
    }
}

#[test]
fn rectangular_model() {
    // Zero values: zone means of the PE curve.
    let mut p = Params::default();
    p.design.stiffness_model = StiffnessModel::Rectangular;
    let (g, m) = build(&p);
    let pe = MeshStiffness::potential_energy_curve(&p, &g).unwrap();
    let beta = g.contact_ratio - 1.0;
    assert_eq!(m.model(), StiffnessModel::Rectangular);
    assert_eq!(m.at(0.3 * beta), pe.double_zone_mean());
    assert_eq!(m.at(beta), pe.single_zone_mean());
    assert!((m.mean() / pe.mean() - 1.0).abs() < 1e-12);
    assert_eq!(m.switch_phases(), &[0.0, beta]);
    // Explicit values.
    let mut p = Params::default();
    p.design.stiffness_model = StiffnessModel::Rectangular;
    p.design.mesh_stiffness_single = 1.0e8;
    p.design.mesh_stiffness_double = 2.0e8;
    let (_, m) = build(&p);
    assert_eq!(m.at(0.0), 2.0e8);
    assert_eq!(m.at(beta - 1e-12), 2.0e8);
    assert_eq!(m.at(beta), 1.0e8);
    assert_eq!(m.at(0.999), 1.0e8);
    let expected = beta * 2.0e8 + (1.0 - beta) * 1.0e8;
    assert!((m.mean() / expected - 1.0).abs() < 1e-14);
    assert!((numeric_mean(&m, 1_000_000) / expected - 1.0).abs() < 1e-5);
    assert!(m.potential_energy().is_none(), "PE not needed");
    // Equal values: no jumps.
    let p = Params {
        design: crate::params::Design {
            mesh_stiffness_single: 1.5e8,
            mesh_stiffness_double: 1.5e8,
            ..p.design
        },
        ..p
    };
    assert!(build(&p).1.switch_phases().is_empty());
    // Single above double is refused, naming both fields.
    let p = Params {
        design: crate::params::Design {
            mesh_stiffness_single: 3e8,
            mesh_stiffness_double: 2e8,
            ..p.design
        },
        ..p
    };
    let g = Geometry::new(&p).unwrap();
    let err = MeshStiffness::new(&p, &g).unwrap_err().to_string();
    assert!(err.contains("mesh_stiffness_single") && err.contains("mesh_stiffness_double"));
    // …also when the double value is derived from the PE curve.
    let p = Params {
        design: crate::params::Design {
            mesh_stiffness_single: 5e8,
            mesh_stiffness_double: 0.0,
            ..p.design
        },
        ..p
    };
    let err = MeshStiffness::new(&p, &g).unwrap_err().to_string();
    assert!(err.contains("potential-energy zone mean"), "{err}");
}

#[test]
fn harmonic_model() {
    let mut p = Params::default();
    p.design.stiffness_model = StiffnessModel::Harmonic;
    p.design.mesh_stiffness_mean = 1.8e8;
    p.design.mesh_stiffness_harmonic_ratio = 0.25;
    let (g, m) = build(&p);
    assert_eq!(m.mean(), 1.8e8);
    assert!((m.at(0.0) - 1.8e8 * 1.25).abs() < 1.0);
    assert!((m.at(0.5) - 1.8e8 * 0.75).abs() < 1.0);
    assert!((m.at(0.25) - 1.8e8).abs() < 1e-3);
    assert!(m.switch_phases().is_empty());
    assert!((numeric_mean(&m, 100_000) / 1.8e8 - 1.0).abs() < 1e-12);
    assert_eq!((m.min(), m.max()), (1.8e8 * 0.75, 1.8e8 * 1.25));
    // Zone means against a numeric average over each zone.
    let beta = g.contact_ratio - 1.0;
    let n = 200_000;
    let zone = |a: f64, b: f64| {
        (0..n)
            .map(|j| m.at(a + (b - a) * (j as f64 + 0.5) / n as f64))
            .sum::<f64>()
            / n as f64
    };
    assert!((zone(0.0, beta) / m.double_zone_mean() - 1.0).abs() < 1e-9);
    assert!((zone(beta, 1.0) / m.single_zone_mean() - 1.0).abs() < 1e-9);
    // Mean 0: the PE mean.
    let mut p0 = p;
    p0.design.mesh_stiffness_mean = 0.0;
    let (_, m0) = build(&p0);
    let pe = MeshStiffness::potential_energy_curve(&p0, &g).unwrap();
    assert_eq!(m0.mean(), pe.mean());
}

#[test]
fn constant_model() {
    let mut p = Params::default();
    p.design.stiffness_model = StiffnessModel::Constant;
    p.design.mesh_stiffness_mean = 2.2e8;
    let (g, m) = build(&p);
    for phi in [0.0, 0.3, 0.99] {
        assert_eq!(m.at(phi), 2.2e8);
    }
    assert_eq!(m.mean(), 2.2e8);
    assert!(m.switch_phases().is_empty());
    let mut p0 = p;
    p0.design.mesh_stiffness_mean = 0.0;
    let (_, m0) = build(&p0);
    let pe = MeshStiffness::potential_energy_curve(&p0, &g).unwrap();
    assert_eq!(m0.at(0.42), pe.mean());
}

#[test]
fn bad_inputs_are_errors_not_nan() {
    let g = Geometry::new(&Params::default()).unwrap();
    let cases: Vec<(Params, &str)> = vec![
        (
            Params {
                design: crate::params::Design {
                    mesh_stiffness_mean: f64::NAN,
                    ..Params::default().design
                },
                ..Params::default()
            },
            "mesh_stiffness_mean",
        ),
        (
            Params {
                design: crate::params::Design {
                    mesh_stiffness_single: -1.0,
                    ..Params::default().design
                },
                ..Params::default()
            },
            "mesh_stiffness_single",
        ),
        (
            Params {
                design: crate::params::Design {
                    mesh_stiffness_harmonic_ratio: 1.0,
                    ..Params::default().design
                },
                ..Params::default()
            },
            "mesh_stiffness_harmonic_ratio",
        ),
        (
            Params {
                design: crate::params::Design {
                    youngs_modulus: f64::INFINITY,
                    ..Params::default().design
                },
                ..Params::default()
            },
            "youngs_modulus",
        ),
    ];
    for (p, field) in cases {
        let err = MeshStiffness::new(&p, &g).unwrap_err().to_string();
        assert!(err.contains(field), "{err} should name {field}");
    }
    // No bore: the PE curve cannot be built…
    let p = with_bores(0.0, 15e-3);
    let g0 = Geometry::new(&p).unwrap();
    let err = MeshStiffness::new(&p, &g0).unwrap_err().to_string();
    assert!(err.contains("bore_diameter_pinion"), "{err}");
    // …but it is not needed when the stiffness is given explicitly.
    let p = Params {
        design: crate::params::Design {
            stiffness_model: StiffnessModel::Constant,
            mesh_stiffness_mean: 1e8,
            ..p.design
        },
        ..p
    };
    assert_eq!(MeshStiffness::new(&p, &g0).unwrap().at(0.5), 1e8);
}

#[test]
fn mean_scales_with_modulus_and_face_width() {
    let base = build(&Params::default()).1.mean();
    let stiff = build(&Params {
        design: crate::params::Design {
            youngs_modulus: 2.0 * 207e9,
            ..Params::default().design
        },
        ..Params::default()
    })
    .1
    .mean();
    assert!((stiff / base - 2.0).abs() < 1e-9);
    let wide = build(&Params {
        design: crate::params::Design {
            face_width: 20e-3,
            ..Params::default().design
        },
        ..Params::default()
    })
    .1
    .mean();
    assert!((wide / base - 2.0).abs() < 1e-9);
}
