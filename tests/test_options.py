"""Options defined once in the engine: its schema (``mpsflow.simulation.option_schema``) lists
every option ``Simulation`` accepts, with types, allowed names and defaults per formulation, and
``sim.parameters`` is what it was before the schema (recorded from the build of commit 2932662)."""

import mpsflow as mf
import pytest
from mpsflow import _core
from mpsflow import scenefile as sf

SCHEMA = mf.simulation.option_schema()


def scene(dim):
    s = mf.Scene(spacing=0.04, dim=dim)
    s.add_tank(mf.Box((0,) * dim, (0.2,) * dim))
    s.add_water(mf.Box((0,) * dim, (0.2,) * (dim - 1) + (0.08,)))
    return s


CASES = {
    "standard": {},
    "mps_basic": {"formulation": "mps_basic"},
    "paper": {"formulation": "paper"},
    "constraint": {"pressure_model": "constraint", "constraint_weight": "smooth", "laplacian_blend": 0.5},
    "mixed": {"source_term": "mixed"},
    "mixed_w": {"source_term": "mixed", "mixed_source_weight": 0.2},
    "paper_omega": {"formulation": "paper", "mic_omega": 0.9},
    "constraint_auto": {"pressure_model": "constraint", "preconditioner": "auto"},
    "mic0": {"preconditioner": "mic0", "collision": False, "collision_distance": 0.3},
    "paper_coll": {"formulation": "paper", "collision": True, "restitution": 0.5},
}
# sim.parameters as the build before the schema (commit 2932662) returned them, key order included
# (since: the standard scheme's cg_tolerance 1e-6, its presets' 1e-8; factor_reuse 4 in the
# standard scheme, 1 in MPS-Basic's and the paper's; neighbor_reuse on in the standard scheme, off
# in the presets; viscosity_radius, the viscous term's own radius, the Laplacian's before)
EXPECTED = {
    (2, "standard"): {
        "dt": 0.001,
        "density": 1000.0,
        "viscosity": 1e-06,
        "gravity": [0.0, -9.81],
        "body_force": [0.0, 0.0],
        "number_density_radius": 2.1,
        "laplacian_radius": 3.1,
        "viscosity_radius": 3.1,
        "surface_threshold": 0.97,
        "relaxation": 0.2,
        "compressibility": 4.5e-10,
        "source_term": "number_density",
        "clip_negative_pressure": True,
        "gradient": "min",
        "gradient_correction": False,
        "pressure_model": "laplacian",
        "collision": True,
        "collision_distance": 0.5,
        "wall_collision_distance": 0.5,
        "restitution": 0.2,
        "shifting": 2.0,
        "dynamic_stabilisation": 0.0,
        "preconditioner": "auto",
        "mic_omega": 0.97,
        # the standard scheme's CG tolerance became 1e-6 (issue 17, STANDARD_CG_TOLERANCE)
        "cg_tolerance": 1e-06,
        "cg_max_iterations": 2000,
        "factor_reuse": 4,
        "cg_kernel": "fused",
        "resistance": "semi_implicit",
        "porosity_smoothing": True,
        "porous_pressure": "harmonic",
        "resistance_gravity": 9.81,
        "speed_limit": 37.585103432077986,
        "max_courant": 1.0,
        "lost_particles": "remove",
        "neighbor_skin": 0.2,
        "neighbor_reuse": True,
        "threads": 1,
        "parallel_threshold": 4000,
        "courant": 0.0,
    },
    (2, "mps_basic"): {
        "dt": 0.001,
        "density": 1000.0,
        "viscosity": 1e-06,
        "gravity": [0.0, -9.81],
        "body_force": [0.0, 0.0],
        "number_density_radius": 2.1,
        "laplacian_radius": 3.1,
        "viscosity_radius": 3.1,
        "surface_threshold": 0.97,
        "relaxation": 0.2,
        "compressibility": 4.5e-10,
        "source_term": "number_density",
        "clip_negative_pressure": True,
        "gradient": "min",
        "gradient_correction": False,
        "pressure_model": "laplacian",
        "collision": True,
        "collision_distance": 0.5,
        "wall_collision_distance": 0.5,
        "restitution": 0.2,
        "shifting": 0.0,
        "dynamic_stabilisation": 0.0,
        "preconditioner": "auto",
        "mic_omega": 0.97,
        "cg_tolerance": 1e-08,
        "cg_max_iterations": 2000,
        "factor_reuse": 1,
        "cg_kernel": "fused",
        "resistance": "semi_implicit",
        "porosity_smoothing": True,
        "porous_pressure": "local",
        "resistance_gravity": 9.81,
        "speed_limit": 37.585103432077986,
        "max_courant": 1.0,
        "lost_particles": "remove",
        "neighbor_skin": 0.2,
        "neighbor_reuse": False,
        "threads": 1,
        "parallel_threshold": 4000,
        "courant": 0.0,
    },
    (2, "paper"): {
        "dt": 0.001,
        "density": 1000.0,
        "viscosity": 1e-06,
        "gravity": [0.0, -9.81],
        "body_force": [0.0, 0.0],
        "number_density_radius": 2.1,
        "laplacian_radius": 2.1,
        "viscosity_radius": 2.1,
        "surface_threshold": 0.97,
        "relaxation": 1.0,
        "compressibility": 0.0,
        "source_term": "number_density",
        "clip_negative_pressure": False,
        "gradient": "own",
        "gradient_correction": False,
        "pressure_model": "laplacian",
        "collision": False,
        "shifting": 0.0,
        "dynamic_stabilisation": 0.0,
        "preconditioner": "ic0",
        "cg_tolerance": 1e-08,
        "cg_max_iterations": 2000,
        "factor_reuse": 1,
        "cg_kernel": "fused",
        "resistance": "explicit",
        "porosity_smoothing": False,
        "porous_pressure": "local",
        "resistance_gravity": 9.81,
        "speed_limit": 37.585103432077986,
        "max_courant": 1.0,
        "lost_particles": "remove",
        "neighbor_skin": 0.2,
        "neighbor_reuse": False,
        "threads": 1,
        "parallel_threshold": 4000,
        "courant": 0.0,
    },
    (2, "constraint"): {
        "dt": 0.001,
        "density": 1000.0,
        "viscosity": 1e-06,
        "gravity": [0.0, -9.81],
        "body_force": [0.0, 0.0],
        "number_density_radius": 2.1,
        "laplacian_radius": 3.1,
        "viscosity_radius": 3.1,
        "surface_threshold": 0.97,
        "relaxation": 0.2,
        "compressibility": 4.5e-10,
        "source_term": "number_density",
        "clip_negative_pressure": True,
        "gradient": "min",
        "gradient_correction": False,
        "pressure_model": "constraint",
        "laplacian_blend": 0.5,
        "constraint_weight": "smooth",
        "collision": True,
        "collision_distance": 0.5,
        "wall_collision_distance": 0.5,
        "restitution": 0.2,
        "shifting": 2.0,
        "dynamic_stabilisation": 0.0,
        "preconditioner": "ic0",
        "cg_tolerance": 1e-06,
        "cg_max_iterations": 2000,
        "factor_reuse": 4,
        "cg_kernel": "fused",
        "resistance": "semi_implicit",
        "porosity_smoothing": True,
        "porous_pressure": "harmonic",
        "resistance_gravity": 9.81,
        "speed_limit": 37.585103432077986,
        "max_courant": 1.0,
        "lost_particles": "remove",
        "neighbor_skin": 0.2,
        "neighbor_reuse": True,
        "threads": 1,
        "parallel_threshold": 4000,
        "courant": 0.0,
    },
    (2, "mixed"): {
        "dt": 0.001,
        "density": 1000.0,
        "viscosity": 1e-06,
        "gravity": [0.0, -9.81],
        "body_force": [0.0, 0.0],
        "number_density_radius": 2.1,
        "laplacian_radius": 3.1,
        "viscosity_radius": 3.1,
        "surface_threshold": 0.97,
        "relaxation": 0.2,
        "compressibility": 4.5e-10,
        "source_term": "mixed",
        "mixed_source_weight": 0.01,
        "clip_negative_pressure": True,
        "gradient": "min",
        "gradient_correction": False,
        "pressure_model": "laplacian",
        "collision": True,
        "collision_distance": 0.5,
        "wall_collision_distance": 0.5,
        "restitution": 0.2,
        "shifting": 2.0,
        "dynamic_stabilisation": 0.0,
        "preconditioner": "auto",
        "mic_omega": 0.97,
        "cg_tolerance": 1e-06,
        "cg_max_iterations": 2000,
        "factor_reuse": 4,
        "cg_kernel": "fused",
        "resistance": "semi_implicit",
        "porosity_smoothing": True,
        "porous_pressure": "harmonic",
        "resistance_gravity": 9.81,
        "speed_limit": 37.585103432077986,
        "max_courant": 1.0,
        "lost_particles": "remove",
        "neighbor_skin": 0.2,
        "neighbor_reuse": True,
        "threads": 1,
        "parallel_threshold": 4000,
        "courant": 0.0,
    },
    (2, "mixed_w"): {
        "dt": 0.001,
        "density": 1000.0,
        "viscosity": 1e-06,
        "gravity": [0.0, -9.81],
        "body_force": [0.0, 0.0],
        "number_density_radius": 2.1,
        "laplacian_radius": 3.1,
        "viscosity_radius": 3.1,
        "surface_threshold": 0.97,
        "relaxation": 0.2,
        "compressibility": 4.5e-10,
        "source_term": "mixed",
        "mixed_source_weight": 0.2,
        "clip_negative_pressure": True,
        "gradient": "min",
        "gradient_correction": False,
        "pressure_model": "laplacian",
        "collision": True,
        "collision_distance": 0.5,
        "wall_collision_distance": 0.5,
        "restitution": 0.2,
        "shifting": 2.0,
        "dynamic_stabilisation": 0.0,
        "preconditioner": "auto",
        "mic_omega": 0.97,
        "cg_tolerance": 1e-06,
        "cg_max_iterations": 2000,
        "factor_reuse": 4,
        "cg_kernel": "fused",
        "resistance": "semi_implicit",
        "porosity_smoothing": True,
        "porous_pressure": "harmonic",
        "resistance_gravity": 9.81,
        "speed_limit": 37.585103432077986,
        "max_courant": 1.0,
        "lost_particles": "remove",
        "neighbor_skin": 0.2,
        "neighbor_reuse": True,
        "threads": 1,
        "parallel_threshold": 4000,
        "courant": 0.0,
    },
    (2, "paper_omega"): {
        "dt": 0.001,
        "density": 1000.0,
        "viscosity": 1e-06,
        "gravity": [0.0, -9.81],
        "body_force": [0.0, 0.0],
        "number_density_radius": 2.1,
        "laplacian_radius": 2.1,
        "viscosity_radius": 2.1,
        "surface_threshold": 0.97,
        "relaxation": 1.0,
        "compressibility": 0.0,
        "source_term": "number_density",
        "clip_negative_pressure": False,
        "gradient": "own",
        "gradient_correction": False,
        "pressure_model": "laplacian",
        "collision": False,
        "shifting": 0.0,
        "dynamic_stabilisation": 0.0,
        "preconditioner": "auto",
        "mic_omega": 0.9,
        "cg_tolerance": 1e-08,
        "cg_max_iterations": 2000,
        "factor_reuse": 1,
        "cg_kernel": "fused",
        "resistance": "explicit",
        "porosity_smoothing": False,
        "porous_pressure": "local",
        "resistance_gravity": 9.81,
        "speed_limit": 37.585103432077986,
        "max_courant": 1.0,
        "lost_particles": "remove",
        "neighbor_skin": 0.2,
        "neighbor_reuse": False,
        "threads": 1,
        "parallel_threshold": 4000,
        "courant": 0.0,
    },
    (2, "constraint_auto"): {
        "dt": 0.001,
        "density": 1000.0,
        "viscosity": 1e-06,
        "gravity": [0.0, -9.81],
        "body_force": [0.0, 0.0],
        "number_density_radius": 2.1,
        "laplacian_radius": 3.1,
        "viscosity_radius": 3.1,
        "surface_threshold": 0.97,
        "relaxation": 0.2,
        "compressibility": 4.5e-10,
        "source_term": "number_density",
        "clip_negative_pressure": True,
        "gradient": "min",
        "gradient_correction": False,
        "pressure_model": "constraint",
        "laplacian_blend": 0.3,
        "constraint_weight": "mps",
        "collision": True,
        "collision_distance": 0.5,
        "wall_collision_distance": 0.5,
        "restitution": 0.2,
        "shifting": 2.0,
        "dynamic_stabilisation": 0.0,
        "preconditioner": "auto",
        "mic_omega": 0.97,
        "cg_tolerance": 1e-06,
        "cg_max_iterations": 2000,
        "factor_reuse": 4,
        "cg_kernel": "fused",
        "resistance": "semi_implicit",
        "porosity_smoothing": True,
        "porous_pressure": "harmonic",
        "resistance_gravity": 9.81,
        "speed_limit": 37.585103432077986,
        "max_courant": 1.0,
        "lost_particles": "remove",
        "neighbor_skin": 0.2,
        "neighbor_reuse": True,
        "threads": 1,
        "parallel_threshold": 4000,
        "courant": 0.0,
    },
    (2, "mic0"): {
        "dt": 0.001,
        "density": 1000.0,
        "viscosity": 1e-06,
        "gravity": [0.0, -9.81],
        "body_force": [0.0, 0.0],
        "number_density_radius": 2.1,
        "laplacian_radius": 3.1,
        "viscosity_radius": 3.1,
        "surface_threshold": 0.97,
        "relaxation": 0.2,
        "compressibility": 4.5e-10,
        "source_term": "number_density",
        "clip_negative_pressure": True,
        "gradient": "min",
        "gradient_correction": False,
        "pressure_model": "laplacian",
        "collision": False,
        "shifting": 2.0,
        "dynamic_stabilisation": 0.0,
        "preconditioner": "mic0",
        "mic_omega": 0.97,
        "cg_tolerance": 1e-06,
        "cg_max_iterations": 2000,
        "factor_reuse": 4,
        "cg_kernel": "fused",
        "resistance": "semi_implicit",
        "porosity_smoothing": True,
        "porous_pressure": "harmonic",
        "resistance_gravity": 9.81,
        "speed_limit": 37.585103432077986,
        "max_courant": 1.0,
        "lost_particles": "remove",
        "neighbor_skin": 0.2,
        "neighbor_reuse": True,
        "threads": 1,
        "parallel_threshold": 4000,
        "courant": 0.0,
    },
    (2, "paper_coll"): {
        "dt": 0.001,
        "density": 1000.0,
        "viscosity": 1e-06,
        "gravity": [0.0, -9.81],
        "body_force": [0.0, 0.0],
        "number_density_radius": 2.1,
        "laplacian_radius": 2.1,
        "viscosity_radius": 2.1,
        "surface_threshold": 0.97,
        "relaxation": 1.0,
        "compressibility": 0.0,
        "source_term": "number_density",
        "clip_negative_pressure": False,
        "gradient": "own",
        "gradient_correction": False,
        "pressure_model": "laplacian",
        "collision": True,
        "collision_distance": 0.5,
        "wall_collision_distance": 0.5,
        "restitution": 0.5,
        "shifting": 0.0,
        "dynamic_stabilisation": 0.0,
        "preconditioner": "ic0",
        "cg_tolerance": 1e-08,
        "cg_max_iterations": 2000,
        "factor_reuse": 1,
        "cg_kernel": "fused",
        "resistance": "explicit",
        "porosity_smoothing": False,
        "porous_pressure": "local",
        "resistance_gravity": 9.81,
        "speed_limit": 37.585103432077986,
        "max_courant": 1.0,
        "lost_particles": "remove",
        "neighbor_skin": 0.2,
        "neighbor_reuse": False,
        "threads": 1,
        "parallel_threshold": 4000,
        "courant": 0.0,
    },
}
# In 3-D the same, with 3-D vectors and, where the preset keeps the standard collision, its
# fluid–wall distance closing the walls' holes (Collision::closing_walls: 0.8 l0).
CLOSING_WALLS = {"standard", "constraint", "mixed", "mixed_w", "constraint_auto"}
EXPECTED.update(
    {
        (3, case): {
            **values,
            "gravity": [0.0, 0.0, -9.81],
            "body_force": [0.0, 0.0, 0.0],
            **({"wall_collision_distance": 0.8} if case in CLOSING_WALLS else {}),
        }
        for (_, case), values in list(EXPECTED.items())
    }
)


@pytest.mark.parametrize("dim, case", list(EXPECTED))
def test_parameters_are_what_they_were_before_the_schema(dim, case):
    got = mf.Simulation(scene(dim), dt=1e-3, **CASES[case]).parameters
    assert list(got.items()) == list(EXPECTED[(dim, case)].items())  # keys, their order, values
    assert all(type(got[k]) is type(v) for k, v in EXPECTED[(dim, case)].items())


def test_the_schema_lists_every_option_the_simulation_accepts():
    names = [o["name"] for o in SCHEMA]
    assert len(names) == len(set(names)) == 43
    with pytest.raises(mf.InvalidParameterError) as err:
        mf.Simulation(scene(2), dt=1e-3, no_such_option=1)
    assert err.value.allowed == "one of " + ", ".join(names)
    # each option is accepted at its default (with the switch it requires)
    switches = {
        "pressure_model='constraint'": {"pressure_model": "constraint"},
        "source_term='mixed'": {"source_term": "mixed"},
        "collision": {"collision": True},
    }
    for o in SCHEMA:
        for formulation, default in o["defaults"].items():
            if default is None:
                continue
            given = {"formulation": formulation, **switches.get(o["requires"], {}), o["name"]: default}
            resolved = _core.resolve_parameters(2, 1e-3, **given)
            assert o["name"] == "formulation" or resolved[o["name"]] == default, (o["name"], formulation)


def test_the_schemas_defaults_are_the_resolved_parameters_of_each_formulation():
    for dim in (2, 3):
        for o in mf.simulation.option_schema(dim):
            for formulation, default in o["defaults"].items():
                resolved = _core.resolve_parameters(dim, 1e-3, formulation=formulation)
                if o["name"] in resolved:
                    assert resolved[o["name"]] == default, (dim, o["name"], formulation)
                else:  # not in use under this preset: a default for when its switch is on, or none
                    assert o["requires"] is not None or default is None or o["name"] == "formulation", (o["name"], formulation)
    one = {o["name"]: o for o in mf.simulation.option_schema(3)}
    assert one["wall_collision_distance"]["defaults"] == {"standard": 0.8, "mps_basic": 0.5, "paper": 0.5}
    assert one["laplacian_radius"]["defaults"] == {"standard": 3.1, "mps_basic": 3.1, "paper": 2.1}
    assert one["mixed_source_weight"]["default"] == 0.01 and one["laplacian_blend"]["default"] == 0.3
    assert one["gravity"]["default"] == [0.0, 0.0, -9.81]
    assert one["formulation"]["allowed"] == ["standard", "mps_basic", "paper"] and one["formulation"]["default"] == "standard"


def test_every_schema_entry_has_a_group_a_type_and_a_doc():
    groups = {"preset", "fluid", "radii", "pressure", "stabilisation", "solver", "porous", "health", "parallel", "time"}
    for o in SCHEMA:
        assert o["group"] in groups and o["type"] in ("float", "int", "bool", "choice", "vector"), o
        assert o["doc"].endswith(".") and len(o["doc"]) > 20, o["name"]
        if o["type"] == "choice":
            assert list(o["meanings"]) == o["allowed"] and o["default"] in o["allowed"]
        else:
            assert o["meanings"] is None and o["allowed"], o["name"]


def test_the_simulation_docstring_names_every_option():
    for o in SCHEMA:
        assert f"``{o['name']}``" in mf.Simulation.__doc__, o["name"]


def test_the_wall_layers_needed_follow_the_resolved_radii():
    s = mf.Scene(spacing=0.02, dim=2, wall_layers=3)
    s.add_tank(mf.Box((0, 0), (0.2, 0.2)))
    s.add_water(mf.Box((0, 0), (0.1, 0.1)))
    with pytest.raises(mf.InvalidParameterError, match="wall_layers"):  # standard: r = 3.1 l0 needs 4 layers
        mf.Simulation(s, dt=1e-3)
    assert mf.Simulation(s, dt=1e-3, formulation="paper").parameters["laplacian_radius"] == 2.1  # 2.1 l0: 3 layers
    with pytest.raises(mf.InvalidParameterError, match="wall_layers"):
        mf.Simulation(s, dt=1e-3, formulation="paper", laplacian_radius=3.5)


def test_numerics_may_be_written_in_tables_per_group():
    flat = sf.dumps(scene(2), dt=1e-3, options={"cg_tolerance": 1e-7, "preconditioner": "ic0", "shifting": 1.0})
    assert "[numerics.solver]" not in flat  # dump writes the flat form, as before
    nested = flat.replace('cg_tolerance = 1e-07\npreconditioner = "ic0"\n', "").replace(
        "[numerics]", '[numerics.solver]\ncg_tolerance = 1e-7\npreconditioner = "ic0"\n\n[numerics]'
    )
    assert nested != flat and "[numerics.solver]" in nested
    case = sf.loads(nested)
    assert case.options == {"cg_tolerance": 1e-7, "preconditioner": "ic0", "shifting": 1.0} and case.dt == 1e-3
    with pytest.raises(mf.InvalidParameterError) as e:  # an option of another group
        sf.loads(nested.replace("[numerics.solver]", "[numerics.solver]\nshifting = 2.0"))
    assert e.value.name == "numerics.solver.shifting" and "cg_tolerance" in e.value.allowed
    with pytest.raises(mf.InvalidParameterError) as e:  # given twice
        sf.loads(nested.replace("[numerics.solver]", "[numerics.stabilisation]\nshifting = 2.0\n\n[numerics.solver]"))
    assert e.value.name == "numerics.stabilisation.shifting"
    with pytest.raises(mf.InvalidParameterError) as e:  # typed as flat, reported with its table
        sf.loads(nested.replace("cg_tolerance = 1e-7", 'cg_tolerance = "small"'))
    assert e.value.name == "numerics.solver.cg_tolerance"
    assert sf.OPTION_GROUPS["solver"][:2] == ("preconditioner", "mic_omega")


def test_the_error_compensating_source_and_the_dynamic_stabilisation_are_checked():
    got = mf.Simulation(scene(2), dt=1e-3, source_term="ecs", dynamic_stabilisation=0.8).parameters
    assert got["source_term"] == "ecs" and got["dynamic_stabilisation"] == 0.8
    assert "mixed_source_weight" not in got  # the mixed source's weight is not the ECS's
    for value in (1.0, -0.1, float("nan")):
        with pytest.raises(mf.InvalidParameterError) as e:
            mf.Simulation(scene(2), dt=1e-3, dynamic_stabilisation=value)
        assert e.value.name == "dynamic_stabilisation" and e.value.allowed.startswith("a coefficient α in [0, 1)")
    with pytest.raises(mf.InvalidParameterError) as e:  # written for eq. (12)'s normalised deviation
        mf.Simulation(scene(2), dt=1e-3, source_term="ecs", pressure_model="constraint")
    assert e.value.name == "source_term" and "pressure_model='constraint'" in e.value.allowed
    with pytest.raises(mf.InvalidParameterError) as e:
        mf.Simulation(scene(2), dt=1e-3, source_term="ec")
    assert e.value.name == "source_term" and "'ecs'" in e.value.allowed
