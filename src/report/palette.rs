//! The colours of the motion classes in every figure and the order legends list them in: one
//! colour per period k (k = 1 … 12 told apart), doubled tori in olives, quasi-periodic sets by their pieces in warm
//! tones, chaos in red, the unclassified in greys, attractors by id.

use plotters::style::RGBColor;

/// A categorical palette of eight colours: attractor ids, and the subsequences of the double
/// section.
pub const CATEGORICAL: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Period k = 1, 2, … (index k − 1): blues, greens and purples a reader tells apart, never the
/// warm tones of tori or the red of chaos. Periods above 12 cycle.
const PERIODIC: [RGBColor; 12] = [
    RGBColor(31, 119, 180),  // 1 blue
    RGBColor(44, 160, 44),   // 2 green
    RGBColor(23, 190, 207),  // 3 cyan
    RGBColor(148, 103, 189), // 4 purple
    RGBColor(0, 68, 27),     // 5 dark green
    RGBColor(8, 48, 107),    // 6 navy
    RGBColor(227, 119, 194), // 7 pink
    RGBColor(0, 128, 128),   // 8 teal
    RGBColor(84, 39, 143),   // 9 violet
    RGBColor(116, 196, 118), // 10 light green
    RGBColor(107, 174, 214), // 11 light blue
    RGBColor(188, 128, 189), // 12 mauve
];

/// Doubled tori (k curves each covering ψ twice), by k = 1, 2, …: olives, apart from the
/// periods' blues and greens and the tori's golds.
const DOUBLED: [RGBColor; 3] = [
    RGBColor(128, 128, 0),
    RGBColor(85, 107, 47),
    RGBColor(189, 183, 107),
];

/// Quasi-periodic sets (a 3-torus), by pieces 1, 2, …: golds and browns.
const TORI: [RGBColor; 6] = [
    RGBColor(230, 159, 0),
    RGBColor(166, 118, 29),
    RGBColor(255, 217, 47),
    RGBColor(140, 81, 10),
    RGBColor(253, 174, 97),
    RGBColor(204, 102, 0),
];

pub const CHAOTIC: RGBColor = RGBColor(200, 0, 30);
pub const UNDETERMINED: RGBColor = RGBColor(165, 165, 165);
pub const FAILED: RGBColor = RGBColor(90, 90, 90);
pub const OUTSIDE: RGBColor = RGBColor(0, 0, 0);

/// What a class label names: period k, a torus of `pieces`, chaos, …, or attractor `id`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Class {
    Attractor(usize),
    Periodic(u32),
    Doubled(u32),
    Torus(u32),
    Chaotic,
    Undetermined,
    Outside,
    Failed,
    Other,
}

fn parse(label: &str) -> Class {
    if let Some(id) = label
        .strip_prefix('A')
        .and_then(|r| r.split(' ').next())
        .and_then(|d| d.parse::<usize>().ok())
    {
        return Class::Attractor(id);
    }
    if let Some(k) = label.strip_prefix("period-").and_then(|k| k.parse().ok()) {
        return Class::Periodic(k);
    }
    if let Some(k) = label
        .strip_prefix("doubled-torus-")
        .and_then(|k| k.parse().ok())
    {
        return Class::Doubled(k);
    }
    if let Some(rest) = label.strip_prefix("quasi-periodic") {
        let pieces = rest
            .strip_prefix(", ")
            .and_then(|r| r.strip_suffix(" pieces"))
            .and_then(|n| n.parse().ok())
            .unwrap_or(1);
        return Class::Torus(pieces);
    }
    match label {
        "chaotic" => Class::Chaotic,
        "undetermined" => Class::Undetermined,
        "outside-model-range" => Class::Outside,
        "diverged/failed" => Class::Failed,
        _ => Class::Other,
    }
}

/// The colour of a class label (`Motion::label`, the maps' "quasi-periodic, N pieces", or an
/// attractor's "A<id> …") in every figure.
pub fn class_color(label: &str) -> RGBColor {
    match parse(label) {
        Class::Attractor(id) => CATEGORICAL[id % CATEGORICAL.len()],
        Class::Periodic(k) => PERIODIC[(k.max(1) as usize - 1) % PERIODIC.len()],
        Class::Doubled(k) => DOUBLED[(k.max(1) as usize - 1) % DOUBLED.len()],
        Class::Torus(p) => TORI[(p.max(1) as usize - 1) % TORI.len()],
        Class::Chaotic => CHAOTIC,
        Class::Undetermined => UNDETERMINED,
        Class::Outside => OUTSIDE,
        Class::Failed => FAILED,
        Class::Other => FAILED,
    }
}

/// Sorts class labels as legends list them: attractors by id, then period-1, period-2, … by
/// k, doubled tori by k, quasi-periodic by pieces, chaotic, undetermined, outside the model's range, failed.
pub fn sort_classes<T>(items: &mut [T], label: impl Fn(&T) -> &str) {
    items.sort_by(|a, b| {
        let (la, lb) = (label(a), label(b));
        parse(la).cmp(&parse(lb)).then_with(|| la.cmp(lb))
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn distance(a: RGBColor, b: RGBColor) -> f64 {
        let d = |x: u8, y: u8| (x as f64 - y as f64).powi(2);
        (d(a.0, b.0) + d(a.1, b.1) + d(a.2, b.2)).sqrt()
    }

    #[test]
    fn every_class_a_map_can_hold_has_its_own_colour() {
        let mut labels: Vec<String> = (1..=12).map(|k| format!("period-{k}")).collect();
        labels.push("quasi-periodic".into());
        labels.extend((2..=6).map(|p| format!("quasi-periodic, {p} pieces")));
        labels.extend((1..=3).map(|k| format!("doubled-torus-{k}")));
        for l in [
            "chaotic",
            "undetermined",
            "outside-model-range",
            "diverged/failed",
        ] {
            labels.push(l.into());
        }
        for (i, a) in labels.iter().enumerate() {
            for b in &labels[i + 1..] {
                let d = distance(class_color(a), class_color(b));
                assert!(d > 40.0, "{a} and {b} are {d:.0} apart");
            }
        }
        // The pair a reader confused: chaos against a torus.
        assert!(distance(CHAOTIC, class_color("quasi-periodic")) > 150.0);
        // Undetermined is visible on white.
        assert!(distance(UNDETERMINED, RGBColor(255, 255, 255)) > 120.0);
    }

    #[test]
    fn legends_list_periods_by_k_then_tori_chaos_and_the_rest() {
        let mut v = vec![
            "undetermined",
            "period-12",
            "chaotic",
            "quasi-periodic, 3 pieces",
            "period-2",
            "doubled-torus-1",
            "quasi-periodic",
            "diverged/failed",
            "period-1",
            "outside-model-range",
        ];
        sort_classes(&mut v, |s| s);
        assert_eq!(
            v,
            [
                "period-1",
                "period-2",
                "period-12",
                "doubled-torus-1",
                "quasi-periodic",
                "quasi-periodic, 3 pieces",
                "chaotic",
                "undetermined",
                "outside-model-range",
                "diverged/failed"
            ]
        );
        let mut a = vec!["A10 chaotic", "A2 period-1"];
        sort_classes(&mut a, |s| s);
        assert_eq!(a, ["A2 period-1", "A10 chaotic"]);
        assert_eq!(class_color("A9 chaotic"), CATEGORICAL[1]);
    }
}
