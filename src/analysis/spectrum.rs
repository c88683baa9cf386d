//! Amplitude spectra (Hann-windowed FFT) and their dominant lines.

use rustfft::{FftPlanner, num_complex::Complex};

/// Single-sided amplitude spectrum of `x` sampled every `dt`: (frequencies in 1/dt units,
/// amplitudes in x's unit, corrected for the Hann window's coherent gain of 1/2). The mean is
/// removed first, so the DC bin carries only what the window leaks.
pub fn amplitude_spectrum(x: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    if n < 2 {
        return (vec![], vec![]);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut buf: Vec<Complex<f64>> = x
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let w = 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos();
            Complex::new((v - mean) * w, 0.0)
        })
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let bins = n / 2 + 1;
    let freqs = (0..bins).map(|k| k as f64 / (n as f64 * dt)).collect();
    // 2/N for single-sided, ×2 for the Hann coherent gain.
    let amps = (0..bins)
        .map(|k| buf[k].norm() * if k == 0 { 2.0 } else { 4.0 } / n as f64)
        .collect();
    (freqs, amps)
}

/// The `count` strongest local maxima (frequency, amplitude), strongest first, skipping DC.
pub fn dominant_lines(freqs: &[f64], amps: &[f64], count: usize) -> Vec<(f64, f64)> {
    let mut peaks: Vec<(f64, f64)> = (1..amps.len())
        .filter(|&k| amps[k] >= amps[k - 1] && (k + 1 == amps.len() || amps[k] > amps[k + 1]))
        .map(|k| (freqs[k], amps[k]))
        .collect();
    peaks.sort_by(|a, b| b.1.total_cmp(&a.1));
    peaks.truncate(count);
    peaks
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_amplitude_and_frequency_of_two_tones() {
        let dt = 1e-3;
        let x: Vec<f64> = (0..4096)
            .map(|i| {
                let t = i as f64 * dt;
                3.0 + 2.0 * (std::f64::consts::TAU * 50.0 * t).sin()
                    + 0.5 * (std::f64::consts::TAU * 120.0 * t).cos()
            })
            .collect();
        let (f, a) = amplitude_spectrum(&x, dt);
        let lines = dominant_lines(&f, &a, 2);
        assert!(
            (lines[0].0 - 50.0).abs() < 0.5 && (lines[1].0 - 120.0).abs() < 0.5,
            "{lines:?}"
        );
        // Scalloping loss of a Hann window is at most 15 %.
        assert!(
            (lines[0].1 - 2.0).abs() < 0.3 && (lines[1].1 - 0.5).abs() < 0.08,
            "{lines:?}"
        );
    }
}
