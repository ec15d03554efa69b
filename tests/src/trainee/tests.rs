//! The trainee's parts against references: the PRNG, the person model, the report.

use super::*;

#[test]
fn splitmix64_matches_the_reference_sequence() {
    // Reference values of SplitMix64 seeded with 0 (Vigna's splitmix64.c).
    let mut r = Rng::new(0);
    assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
    assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    assert_eq!(r.next_u64(), 0x06C4_5D18_8009_454F);
}

#[test]
fn normals_have_unit_variance() {
    let mut r = Rng::new(7);
    let v: Vec<f64> = (0..20_000).map(|_| r.normal()).collect();
    let (m, sd) = mean_sd(&v);
    assert!(m.abs() < 0.03, "mean {m}");
    assert!((sd - 1.0).abs() < 0.03, "sd {sd}");
}

#[test]
fn sines_have_unit_rms() {
    let mut r = Rng::new(3);
    let s = Sines::new(&mut r, 4, [0.3, 2.0]);
    let n = 200_000;
    let ms = (0..n).map(|k| s.at(k as f64 * 0.01).powi(2)).sum::<f64>() / n as f64;
    assert!((ms.sqrt() - 1.0).abs() < 0.05, "rms {}", ms.sqrt());
}

#[test]
fn min_jerk_goes_from_0_to_1() {
    assert_eq!(min_jerk(0.0), 0.0);
    assert_eq!(min_jerk(1.0), 1.0);
    assert!((min_jerk(0.5) - 0.5).abs() < 1e-12);
}

#[test]
fn the_default_trainee_is_valid_and_nonsense_is_not() {
    TraineeConfig::default().validate().unwrap();
    let no_spacing = TraineeConfig {
        key_spacing_m: [0.0, 0.01],
        ..TraineeConfig::default()
    };
    assert!(no_spacing.validate().is_err());
    let reversed = TraineeConfig {
        think_s: [3.0, 1.0],
        ..TraineeConfig::default()
    };
    assert!(reversed.validate().is_err());
}

#[test]
fn mean_sd_of_a_small_set() {
    let (m, sd) = mean_sd(&[1.0, 2.0, 3.0]);
    assert_eq!(m, 2.0);
    assert!((sd - 1.0).abs() < 1e-12);
}
