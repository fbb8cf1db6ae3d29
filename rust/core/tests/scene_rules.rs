//! The rules that tie the options to the scene, checked by `Simulation::from_description`.

use mpsflow_core::options::OptionValue;
use mpsflow_core::scene::description::{MediumDescription, SceneDescription, Shape, ShapeKind, Zone, ZoneShapeDescription};
use mpsflow_core::{MpsError, Simulation};

fn tank(wall_layers: usize) -> SceneDescription {
    SceneDescription {
        spacing: 0.02,
        dim: 2,
        wall_layers,
        free_surface: true,
        packing: Default::default(),
        shapes: vec![
            Shape { kind: ShapeKind::OpenTank, lo: vec![0.0, 0.0], hi: vec![0.2, 0.2] },
            Shape { kind: ShapeKind::Water, lo: vec![0.0, 0.0], hi: vec![0.1, 0.1] },
        ],
        periodic: vec![],
        domain: None,
        zones: vec![],
        inflow: None,
        outflow: None,
    }
}

fn refused(d: &SceneDescription, options: &[(&str, OptionValue)]) -> (String, String) {
    match Simulation::<2>::from_description(d, 1e-3, options) {
        Err(MpsError::InvalidParameter { name, allowed, .. }) => (name, allowed),
        Err(other) => panic!("expected an invalid parameter, got {other}"),
        Ok(_) => panic!("expected an invalid parameter, got a simulation"),
    }
}

#[test]
fn the_wall_layers_must_cover_the_largest_radius_of_the_resolved_parameters() {
    // the default Laplacian radius 3.1 l0 needs 4 layers; the paper's 2.1 l0 needs 3
    let (name, allowed) = refused(&tank(3), &[]);
    assert_eq!(name, "wall_layers");
    assert!(allowed.contains("at least 4 layers") && allowed.contains("3.1"), "{allowed}");
    assert!(Simulation::<2>::from_description(&tank(3), 1e-3, &[("formulation", OptionValue::Text("paper".into()))]).is_ok());
    assert!(Simulation::<2>::from_description(&tank(4), 1e-3, &[] as &[(&str, OptionValue)]).is_ok());
    let (name, _) = refused(&tank(3), &[("formulation", OptionValue::Text("paper".into())), ("laplacian_radius", OptionValue::Float(3.5))]);
    assert_eq!(name, "wall_layers");
}

#[test]
fn porous_options_need_a_porous_zone() {
    let (name, allowed) = refused(&tank(4), &[("resistance", OptionValue::Text("explicit".into()))]);
    assert_eq!(name, "resistance");
    assert!(allowed.contains("porous zones"), "{allowed}");
    let mut porous = tank(4);
    porous.zones.push(Zone {
        shape: ZoneShapeDescription::Box { lo: vec![0.1, 0.0], hi: vec![0.2, 0.1] },
        medium: MediumDescription { porosity: 0.4, a: 3.0, b: 5.0, gamma: 0.34 },
    });
    assert!(Simulation::<2>::from_description(&porous, 1e-3, &[("resistance", OptionValue::Text("explicit".into()))]).is_ok());
}

#[test]
fn an_option_error_comes_before_a_scene_error() {
    let mut bad = tank(4);
    bad.shapes[1].hi = vec![0.1];
    let (name, _) = refused(&bad, &[("relaxation", OptionValue::Float(2.0))]);
    assert_eq!(name, "relaxation");
    assert_eq!(refused(&bad, &[]).0, "box hi");
}
