//! The `pistongap` binary from outside: a quarter revolution to CSV and fields, and the FMU's
//! errors for bad values.

use std::process::Command;

fn pistongap(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pistongap"))
        .args(args)
        .output()
        .expect("the binary runs")
}

#[test]
fn a_quarter_revolution_writes_the_outputs_and_the_fields() {
    let dir = std::env::temp_dir().join(format!("pistongap-cli-{}", std::process::id()));
    let (csv, fields) = (dir.join("run.csv"), dir.join("fields"));
    std::fs::create_dir_all(&dir).unwrap();
    let out = pistongap(&[
        "--revolutions",
        "0.25",
        "--step",
        "2",
        "--set",
        "n_circ=24",
        "--set",
        "n_axial=12",
        "--set",
        "pressure_solver=direct",
        "--csv",
        csv.to_str().unwrap(),
        "--fields",
        fields.to_str().unwrap(),
        "--fields-every",
        "30",
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(rows.len(), 45);
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let last = rows.last().unwrap();
    // 45 steps of 2° from ODC, on the high-pressure stroke at 320 bar.
    assert!((last[col("shaft_angle_deg")] - 90.0).abs() < 1e-6);
    assert_eq!(last[col("p_DC_bar")], 320.0);
    assert!(last[col("Q_leak_l_min")] > 0.0 && last[col("P_loss_W")] > 0.0);
    assert!(last[col("p_max_film_bar")] >= 320.0);
    // Fields at 0°, 30°, 60° and 90°.
    let pvd = std::fs::read_to_string(fields.join("fields.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 4, "{pvd}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_values_get_the_fmus_errors() {
    for (set, expected) in [
        ("m_K=1000", "m_K = 1000 is outside [0.0001, 100]"),
        ("n_circ=abc", "n_circ=abc: not an integer"),
        ("fluid_model=oily", "not an item of the enumeration"),
        ("no_such=1", "no variable named \"no_such\""),
        ("h_min=NaN", "h_min = NaN is not a finite number"),
    ] {
        let out = pistongap(&["--set", set, "--quiet", "--csv", "/dev/null"]);
        assert!(!out.status.success(), "{set} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expected), "{set}: {err}");
    }
    let out = pistongap(&["--swash", "20", "--quiet", "--csv", "/dev/null"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("swash_angle = 0.349"));
}
