//! Prints the arm's calibration figures (the numbers in docs/arm-model.md):
//! `cargo test -p solver --test arm_report -- --nocapture`.
//! It asserts only that the numbers are finite; the checks are in arm_calibration.rs.

use solver::arm::{ArmModel, MuscleGroup};

#[test]
fn report() {
    let arm = ArmModel::bundled().expect("bundled arm.json");
    let deg = f64::to_radians;
    println!(
        "{:<20} {:>9} {:>9} {:>9} {:>9}",
        "muscle", "L88 mm", "T1 mm", "r90 mm", "r100 mm"
    );
    for (i, m) in arm.muscles().iter().enumerate() {
        let l = arm.muscle_length(i, arm.theta0());
        println!(
            "{:<20} {:>9.2} {:>9.1} {:>9.2} {:>9.2}",
            m.name,
            l * 1e3,
            m.table1_length_m * 1e3,
            arm.moment_arm(i, deg(90.0)) * 1e3,
            arm.moment_arm(i, deg(100.0)) * 1e3
        );
        assert!(l.is_finite());
    }
    println!("angle  M_f_active  M_f_passive  M_e_active  M_e_passive");
    for a in (20..=140).step_by(5) {
        let f = arm.isometric_moment(MuscleGroup::Flexor, deg(a as f64));
        let e = arm.isometric_moment(MuscleGroup::Extensor, deg(a as f64));
        println!(
            "{a:>5} {:>11.2} {:>12.2} {:>11.2} {:>12.2}",
            f.active, f.passive, e.active, e.passive
        );
    }
    let c = arm.capacities(0.05);
    println!(
        "M_f(88) = {:.3} N m, M_e(88) = {:.3} N m, c_e = {}, c_f = {:.5}",
        c.m_f, c.m_e, c.c_e, c.c_f
    );
    println!(
        "I_axis = {:.2} kg cm2 (no added mass), {:.2} kg cm2 (with hand mass)",
        arm.lower_arm_inertia(false) * 1e4,
        arm.lower_arm_inertia(true) * 1e4
    );
    for (af, ae, label) in [
        (c.c_f, c.c_e, "co-contraction"),
        (0.005, 0.005, "minimum activation"),
    ] {
        let s = arm.small_signal(arm.theta0(), af, ae);
        println!(
            "small signal at 88°, {label} (a_f = {af:.4}, a_e = {ae:.4}): moment {:.4} N m",
            s.moment
        );
        for (name, g) in [("flexor", s.flexor), ("extensor", s.extensor)] {
            println!(
                "  {name:<8} K_active {:.3}  K_passive {:.3} N m/rad; B_stretched {:.3}  B_shortening {:.4}  B_parallel {:.4} N m s/rad",
                g.stiffness_active, g.stiffness_passive, g.damping_stretched, g.damping_shortening, g.damping_parallel
            );
        }
        println!(
            "  total K {:.3} N m/rad; B flexing {:.3}, extending {:.3} N m s/rad",
            s.stiffness, s.damping_flexing, s.damping_extending
        );
        assert!(s.stiffness.is_finite());
    }
}
