//! Tests of the axis syntax: ranges, geometric ranges, lists, target kinds, factors, ties, labels.

use super::*;

#[test]
fn axes_parse_ranges_and_lists() {
    let a = Axis::parse("impact.Fx=20:40:5", AxisKind::Plant).unwrap();
    assert_eq!(a.grid(), vec![20.0, 25.0, 30.0, 35.0, 40.0]);
    let a = Axis::parse("link.m=0.8:1.2:0.1", AxisKind::Mismatch).unwrap();
    assert_eq!(a.grid().len(), 5);
    assert!((a.grid()[4] - 1.2).abs() < 1e-12);
    let a = Axis::parse("impact.Fy=1,2.5", AxisKind::Plant).unwrap();
    assert_eq!(a.grid(), vec![1.0, 2.5]);
    assert_eq!(a.column(), "impact.Fy");
    assert_eq!(
        Axis::parse("link.a=1:2:1", AxisKind::Mismatch),
        Err(SweepError::Mismatch {
            name: "link.a".into()
        })
    );
    for bad in [
        "x",
        "x=",
        "=1",
        "x=1:2",
        "x=2:1:1",
        "x=1:2:0",
        "x=a,b",
        "x=1:nan:1",
    ] {
        assert!(Axis::parse(bad, AxisKind::Plant).is_err(), "{bad}");
    }
}

#[test]
fn the_grid_is_the_cartesian_product_and_samples_are_seeded() {
    let axes = [
        Axis::parse("a=1,2", AxisKind::Plant).unwrap(),
        Axis::parse("b=10:30:10", AxisKind::Plant).unwrap(),
    ];
    let grid = plan(&axes, None, 0);
    assert_eq!(grid.len(), 6);
    assert_eq!(grid[0], vec![1.0, 10.0]);
    assert_eq!(grid[5], vec![2.0, 30.0]);
    let s1 = plan(&axes, Some(50), 7);
    assert_eq!(s1, plan(&axes, Some(50), 7));
    assert_ne!(s1, plan(&axes, Some(50), 8));
    assert!(s1
        .iter()
        .all(|p| (p[0] == 1.0 || p[0] == 2.0) && (10.0..=30.0).contains(&p[1])));
}

#[test]
fn the_policy_argument_names_a_list_both_or_all() {
    assert_eq!(
        policies("both").unwrap(),
        [PolicyKind::Fixed, PolicyKind::SoftGrasp]
    );
    assert_eq!(policies("all").unwrap(), PolicyKind::ALL);
    assert_eq!(policies("motor").unwrap(), PolicyKind::MOTOR);
    assert_eq!(
        policies("fixed,motor-plan,softest").unwrap(),
        [
            PolicyKind::Fixed,
            PolicyKind::MotorPlan,
            PolicyKind::Softest
        ]
    );
    assert_eq!(policies("fixed").unwrap(), [PolicyKind::Fixed]);
    assert_eq!(
        policies("switching,cdeoloc-held").unwrap(),
        [PolicyKind::Switching, PolicyKind::CdeolocHeld]
    );
    assert!(policies("fixed,fixed").is_err());
    assert!(policies("fixed,").is_err());
    assert_eq!(policies("magic"), Err(SweepError::Policy("magic".into())));
}

#[test]
fn tied_axes_name_their_targets_with_kinds_and_factors() {
    let a = Axis::parse(
        "peak_torque@joint[1].tau_r_max+joint[2].tau_r_max+setting:soft_grasp.motor_limits.tau_max=10,20",
        AxisKind::Plant,
    )
    .unwrap();
    assert_eq!(a.column(), "peak_torque");
    assert_eq!(a.targets.len(), 3);
    assert_eq!(a.targets[0].kind, AxisKind::Plant);
    assert_eq!(a.targets[2].kind, AxisKind::Setting);
    assert_eq!(a.targets[2].name, "soft_grasp.motor_limits.tau_max");
    assert_eq!(a.describe()["kind"], "tied");
    assert_eq!(a.describe()["column"], "peak_torque");
    // Without a label the column lists the targets; a factor scales the target's value.
    let b = Axis::parse(
        "joint[1].Jr+setting:soft_grasp.absmc.j_hat*0.8=0.106",
        AxisKind::Plant,
    )
    .unwrap();
    assert_eq!(b.column(), "joint[1].Jr+setting.soft_grasp.absmc.j_hat*0.8");
    assert_eq!(b.targets[1].factor, 0.8);
    assert!((b.targets[1].value(0.106) - 0.0848).abs() < 1e-15);
    // The flag's kind is the default; a prefix overrides it.
    let c = Axis::parse("soft_grasp.motor_limits.v_max=20,40", AxisKind::Setting).unwrap();
    assert_eq!(c.column(), "setting.soft_grasp.motor_limits.v_max");
    assert_eq!(c.describe()["kind"], "setting");
    assert_eq!(c.describe()["name"], "soft_grasp.motor_limits.v_max");
    let d = Axis::parse("mismatch:link.m+param:impact.Fx*10=1,2", AxisKind::Setting).unwrap();
    assert_eq!(d.targets[0].kind, AxisKind::Mismatch);
    assert_eq!(d.targets[1].kind, AxisKind::Plant);
    for (bad, needle) in [
        ("motor:x=1", "unknown target kind"),
        ("param:=1", "empty name"),
        ("setting:a..b=1", "none empty"),
        ("setting:mismatch.base.m=1", "mismatch table"),
        ("mismatch:link.a=1", "unknown mismatch"),
        ("x*0=1", "factor of 0"),
        ("x*abc=1", "not a finite number"),
        ("@x=1", "expected"),
        ("a+b@x=1", "expected"),
        ("x+=1", "empty name"),
    ] {
        let err = Axis::parse(bad, AxisKind::Plant).unwrap_err().to_string();
        assert!(err.contains(needle), "{bad}: {err}");
    }
}

#[test]
fn geometric_ranges_include_both_ends_and_draw_log_uniformly() {
    let a = Axis::parse("x=10:160:*2", AxisKind::Plant).unwrap();
    assert_eq!(a.grid(), vec![10.0, 20.0, 40.0, 80.0, 160.0]);
    assert_eq!(a.describe()["range"]["ratio"], 2.0);
    // Six log-spaced points from 10 to 160: the ratio 16^(1/5), the end within the tolerance.
    let r = 16f64.powf(0.2);
    let six = Axis::parse(&format!("x=10:160:*{r}"), AxisKind::Plant)
        .unwrap()
        .grid();
    assert_eq!(six.len(), 6);
    assert!((six[5] - 160.0).abs() < 1e-9);
    for bad in [
        "x=0:10:*2",
        "x=10:1:*2",
        "x=1:10:*1",
        "x=1:10:*0.5",
        "x=-1:10:*2",
    ] {
        assert!(
            matches!(
                Axis::parse(bad, AxisKind::Plant),
                Err(SweepError::Geometric { .. })
            ),
            "{bad}"
        );
    }
    // Log-uniform: about half the draws below the geometric mean 40, none outside the range.
    let draws = plan(&[a], Some(4000), 3);
    assert!(draws.iter().all(|p| (10.0..=160.0).contains(&p[0])));
    let below = draws.iter().filter(|p| p[0] < 40.0).count() as f64 / 4000.0;
    assert!((below - 0.5).abs() < 0.03, "{below}");
}
