//! `arm plot`'s SVG: a byte-stable snapshot for the paper's case a, and
//! structural checks (well-formed tags, the object outlines, the sweeps).

use armscript::compile::Source;
use armscript::kinematics::Arm;
use armscript::plot::{self, View};
use armscript::profile::Profile;
use armscript::run::{self, RunOptions};
use armscript::world::World;

fn plot_of(world: &str, view: View) -> String {
    let text = std::fs::read_to_string("scripts/search_and_grasp.arm").expect("script");
    let src = Source::new("search_and_grasp.arm", text);
    let w = World::from_toml(&std::fs::read_to_string(world).expect("world")).expect("valid world");
    let program = run::check(&src, &Profile::rm101()).expect("checks");
    let r = run::run_sim(&program, Box::new(w.clone()), RunOptions::default());
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.sweeps.len(), 2, "wide and local sweeps kept");
    plot::svg(&Arm::new(Profile::rm101()), &w, &r, view)
}

#[test]
fn case_a_snapshot() {
    let svg = plot_of("scripts/worlds/paper-a.toml", View::Both);
    assert_eq!(
        svg,
        plot_of("scripts/worlds/paper-a.toml", View::Both),
        "byte-stable"
    );
    insta::assert_snapshot!(svg);
}

#[test]
fn structure() {
    let svg = plot_of("scripts/worlds/can-53.toml", View::Both);
    assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
    assert!(svg.trim_end().ends_with("</svg>"));
    // Every tag opened is closed or self-closing.
    let opens = svg.matches('<').count();
    assert_eq!(opens, svg.matches('>').count());
    for tag in ["g", "title", "svg", "line", "circle", "polygon"] {
        let open =
            svg.matches(&format!("<{tag}>")).count() + svg.matches(&format!("<{tag} ")).count();
        let self_closed = svg
            .split(&format!("<{tag} "))
            .skip(1)
            .filter(|rest| rest.split('>').next().is_some_and(|t| t.ends_with('/')))
            .count();
        assert_eq!(
            open - self_closed,
            svg.matches(&format!("</{tag}>")).count(),
            "<{tag}>"
        );
    }
    // The can's outline in both views (a section and a circle), sweep readings, edges.
    assert!(svg.contains(r#"<rect class="object""#));
    assert!(svg.contains(r#"<circle class="object""#));
    assert!(svg.contains(r#"class="reading""#));
    assert_eq!(svg.matches(r#"class="edge""#).count(), 4);
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
    let side = plot_of("scripts/worlds/paper-a.toml", View::Side);
    assert!(side.contains(r#"class="pedestal""#) && !side.contains(r#"class="top""#));
}
