use fluxcal_report::*;
fn main() {
    let nan = f64::NAN;
    let n = 1_000_000;
    let mut long: Vec<f64> = (0..n).map(|i| 0.8 * (i as f64 / 3.0).sin()).collect();
    long[654_321] = 40.0;
    let input = ReportInput {
        title: "edge".into(),
        summary: vec![],
        probes: vec![
            ProbeSeries::default(),
            ProbeSeries {
                name: "constant".into(),
                before_error_nt: vec![50_000.0; 100],
                after_error_nt: vec![0.0; 100],
                direction_azimuth_deg: vec![10.0; 100],
                direction_elevation_deg: vec![0.0; 100],
            },
            ProbeSeries {
                name: "long".into(),
                before_error_nt: (0..n).map(|i| 300.0 * (i as f64 / 5e4).sin()).collect(),
                after_error_nt: long,
                direction_azimuth_deg: (0..n).map(|i| (i as f64 * 7.3) % 360.0 - 180.0).collect(),
                direction_elevation_deg: (0..n).map(|i| 80.0 * (i as f64 / 9e3).sin()).collect(),
            },
        ],
        inter_probe: vec![
            PairSeries::default(),
            PairSeries {
                name: "P3 − P1".into(),
                before_nt: vec![nan, 1.0, nan, 3.0],
                after_nt: vec![2.0; 10],
            },
            PairSeries {
                name: "P4 − P1".into(),
                before_nt: vec![5.0, 1.0, 4.0, 3.0],
                after_nt: vec![2.5; 10],
            },
        ],
        notes: vec![],
    };
    write_report(std::path::Path::new("/tmp/fluxcal-report-edge"), &input).unwrap();
}
