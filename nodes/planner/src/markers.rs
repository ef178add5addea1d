//! The learned planner's attention as `visualization_msgs/MarkerArray`
//! (`/planner/attention_markers`, published by the planner node at each decision and emitted
//! by the in-process pipeline the same way): a `DELETEALL` first, then one line from the AV to
//! each observed HV, as wide as the attention the AV's query gave that HV's row (mean over the
//! heads), with a label holding the weight.
//!
//! The planner publishes it, not the simulator: the weights are the planner's output, computed
//! from the states of one stamp, so the lines are drawn between the positions the policy saw
//! and stamped with them; the simulator would have to subscribe to the planner to draw them.

use crate::learned::Decision;
use socialdrive_msgs::msg::{VehicleState, VehicleStateArray};
use socialdrive_msgs::visualization_msgs::{Marker, MarkerArray};
use socialdrive_sim::markers::{colours, delete_all, marker, point};

/// Namespace of the attention lines (id = the HV's id).
pub const NS_ATTENTION: &str = "attention";
/// Namespace of the attention labels (id = the HV's id).
pub const NS_ATTENTION_LABELS: &str = "attention_weights";

/// How attention is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttentionMarkerConfig {
    /// Line width for a weight of 0 [m].
    pub min_width: f64,
    /// Line width for a weight of 1 [m]; widths grow linearly in between.
    pub max_width: f64,
    /// Height of the lines above the road [m] (above the vehicle boxes).
    pub height: f64,
    /// Height of a label's letters [m].
    pub label_size: f64,
}

impl Default for AttentionMarkerConfig {
    fn default() -> Self {
        Self { min_width: 0.05, max_width: 1.5, height: 1.8, label_size: 0.9 }
    }
}

/// Per row, the attention weight averaged over the heads (empty when there are none).
pub fn mean_attention(attention: &[Vec<f32>]) -> Vec<f64> {
    let Some(rows) = attention.iter().map(Vec::len).min() else { return Vec::new() };
    (0..rows).map(|r| attention.iter().map(|h| f64::from(h[r])).sum::<f64>() / attention.len() as f64).collect()
}

/// The line width for `weight` (clamped to [0, 1]; a non-finite weight draws the thinnest).
pub fn line_width(weight: f64, cfg: &AttentionMarkerConfig) -> f64 {
    let w = if weight.is_finite() { weight.clamp(0.0, 1.0) } else { 0.0 };
    cfg.min_width + (cfg.max_width - cfg.min_width) * w
}

/// The attention of `decision` over the vehicles of `states` (the states it was taken on), or
/// `None` when the decision carries no attention (an MLP policy, or a fallback) or the states
/// hold no AV. HVs whose row or position is missing get no line.
pub fn attention_markers(
    states: &VehicleStateArray,
    decision: &Decision,
    cfg: &AttentionMarkerConfig,
) -> Option<MarkerArray> {
    if decision.attention.is_empty() {
        return None;
    }
    let av = states.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV)?;
    let stamp = &states.header.stamp;
    let weights = mean_attention(&decision.attention);
    let mut lines = Vec::new();
    let mut labels = Vec::new();
    for (&weight, id) in weights.iter().zip(&decision.row_ids) {
        let Some(id) = *id else { continue };
        if id == av.id {
            continue;
        }
        let Some(hv) = states.vehicles.iter().find(|v| v.id == id) else { continue };
        if ![hv.x, hv.y, av.x, av.y].iter().all(|x| x.is_finite()) {
            continue;
        }
        let mut line = marker(stamp, NS_ATTENTION, id as i32, Marker::LINE_LIST);
        line.points = vec![point(av.x, av.y, cfg.height), point(hv.x, hv.y, cfg.height)];
        line.scale.x = line_width(weight, cfg);
        line.color = colours::ATTENTION;
        lines.push(line);
        let mut label = marker(stamp, NS_ATTENTION_LABELS, id as i32, Marker::TEXT_VIEW_FACING);
        label.pose.position = point(0.5 * (av.x + hv.x), 0.5 * (av.y + hv.y), cfg.height + cfg.label_size);
        label.scale.z = cfg.label_size;
        label.color = colours::ATTENTION;
        label.text = format!("{weight:.2}");
        labels.push(label);
    }
    let mut markers = Vec::with_capacity(1 + lines.len() + labels.len());
    markers.push(delete_all(stamp));
    markers.extend(lines);
    markers.extend(labels);
    Some(MarkerArray { markers })
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialdrive_msgs::std_msgs::Header;
    use socialdrive_sim::convert::time_from_secs;

    fn vehicle(id: u32, role: u8, x: f64, y: f64) -> VehicleState {
        VehicleState { id, role, x, y, length: 5.0, width: 2.0, ..Default::default() }
    }

    fn decision(attention: Vec<Vec<f32>>, row_ids: Vec<Option<u32>>) -> Decision {
        Decision {
            action: 1,
            probabilities: [0.2, 0.5, 0.3],
            value: 0.0,
            log_prob: 0.5f32.ln(),
            policy_version: 1,
            attention,
            row_ids,
            rows_without_prior: 0,
            fallback: false,
        }
    }

    fn states() -> VehicleStateArray {
        VehicleStateArray {
            header: Header { stamp: time_from_secs(1.2), frame_id: "intersection".into() },
            vehicles: vec![
                vehicle(0, VehicleState::ROLE_AV, 2.0, -30.0),
                vehicle(5, VehicleState::ROLE_HV, -20.0, -2.0),
                vehicle(6, VehicleState::ROLE_HV, 2.0, 25.0),
                vehicle(9, VehicleState::ROLE_HV, 40.0, 2.0),
            ],
        }
    }

    #[test]
    fn line_widths_follow_the_weights() {
        // Two heads; rows: the AV itself, HVs 5, 6, 9, then an empty row.
        let attention = vec![vec![0.1, 0.5, 0.1, 0.3, 0.0], vec![0.3, 0.3, 0.3, 0.1, 0.0]];
        let ids = vec![Some(0), Some(5), Some(6), Some(9), None];
        let s = states();
        let m = attention_markers(&s, &decision(attention, ids), &AttentionMarkerConfig::default()).unwrap().markers;
        assert_eq!(m[0].action, Marker::DELETEALL);
        let lines: Vec<&Marker> = m.iter().filter(|k| k.ns == NS_ATTENTION).collect();
        assert_eq!(lines.iter().map(|l| l.id).collect::<Vec<_>>(), [5, 6, 9], "one line per observed HV");
        assert_eq!(m.len(), 1 + 2 * 3, "a line and a label per HV");
        // Mean weights 0.4, 0.2, 0.2: HV 5's line is the widest, 6 and 9 equal.
        let widths: Vec<f64> = lines.iter().map(|l| l.scale.x).collect();
        assert!(widths[0] > widths[1] && (widths[1] - widths[2]).abs() < 1e-6, "{widths:?}");
        let cfg = AttentionMarkerConfig::default();
        assert!((widths[0] - line_width(0.4, &cfg)).abs() < 1e-6);
        // From the AV to the HV.
        let l = lines[0];
        assert_eq!((l.points[0].x, l.points[0].y, l.points[1].x, l.points[1].y), (2.0, -30.0, -20.0, -2.0));
        assert!(m.iter().all(|k| k.header.stamp == s.header.stamp && k.header.frame_id == "intersection"));
        let label = m.iter().find(|k| k.ns == NS_ATTENTION_LABELS && k.id == 5).unwrap();
        assert_eq!(label.text, "0.40");
    }

    #[test]
    fn widths_grow_with_the_weight_and_odd_weights_draw_thin() {
        let cfg = AttentionMarkerConfig::default();
        let ws: Vec<f64> = [0.0, 0.1, 0.5, 0.9, 1.0].iter().map(|&w| line_width(w, &cfg)).collect();
        assert!(ws.windows(2).all(|w| w[0] < w[1]), "{ws:?}");
        assert_eq!((ws[0], ws[4]), (cfg.min_width, cfg.max_width));
        assert_eq!(line_width(f64::NAN, &cfg), cfg.min_width);
        assert_eq!(line_width(7.0, &cfg), cfg.max_width);
    }

    #[test]
    fn no_attention_no_markers_and_missing_vehicles_are_skipped() {
        let s = states();
        assert!(attention_markers(&s, &decision(Vec::new(), vec![Some(0)]), &Default::default()).is_none());
        let no_av = VehicleStateArray { vehicles: s.vehicles[1..].to_vec(), ..s.clone() };
        let d = decision(vec![vec![0.5, 0.5]], vec![Some(0), Some(5)]);
        assert!(attention_markers(&no_av, &d, &Default::default()).is_none());
        // A row whose vehicle is not in the states draws nothing.
        let d = decision(vec![vec![0.2, 0.4, 0.4]], vec![Some(0), Some(5), Some(77)]);
        let m = attention_markers(&s, &d, &Default::default()).unwrap().markers;
        assert_eq!(m.iter().filter(|k| k.ns == NS_ATTENTION).count(), 1);
    }
}
