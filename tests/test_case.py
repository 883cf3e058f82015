"""Case files: the shipped cases load; bad input gives one clear error naming the key."""

import tomllib
from dataclasses import replace

import pytest
from _paths import CASES

from gearwear_ccx.common.errors import InputError
from gearwear_ccx.inputs.case import BUILTIN_MATERIALS, load_case, parse_case


def _seed_data():
    with (CASES / "seed_pom_steel.toml").open("rb") as fh:
        return tomllib.load(fh)


def test_seed_case_matches_table_1(seed_case):
    c = seed_case
    assert c.name == "seed-pom-steel"
    assert c.pair.module_mm == 2.5 and c.pair.pressure_angle_deg == 20.0
    assert (c.pair.pinion.teeth, c.pair.gear.teeth) == (36, 36)
    assert c.face_width_mm == 14.0 and c.torque_Nm == 16.0 and c.cycles == 1_000_000
    assert c.pinion_material.youngs_modulus_MPa == 2600.0
    assert c.pinion_material.poisson_ratio == 0.386
    assert c.pinion_material.wear_coefficient_mm3_per_Nmm == pytest.approx(3.4e-9)
    assert c.gear_material.youngs_modulus_MPa == 210000.0
    assert c.mesh.contact_size_mm == 0.045 and c.mesh.global_size_mm == 1.0
    assert c.pair.rack.dedendum == 1.25 and c.pair.rack.root_radius == 0.38


@pytest.mark.parametrize("path", sorted(CASES.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_case_loads_and_meshes_geometrically(path):
    from gearwear_ccx.gear.geometry import pair_geometry

    case = load_case(path)
    geo = pair_geometry(case.pair)
    assert geo.contact_ratio > 1.0


def test_builtin_material_overridden_in_part():
    data = _seed_data()
    data["materials"] = {"POM": {"wear_coefficient_mm3_per_Nm": 5e-6}}
    c = parse_case(data)
    assert c.pinion_material.wear_coefficient_mm3_per_Nm == 5e-6
    assert c.pinion_material.youngs_modulus_MPa == BUILTIN_MATERIALS["POM"].youngs_modulus_MPa


def test_rack_override():
    data = _seed_data()
    data["rack"] = {"dedendum_coefficient": 1.4, "root_radius_coefficient": 0.3}
    c = parse_case(data)
    assert c.pair.rack.dedendum == 1.4 and c.pair.rack.root_radius == 0.3
    assert c.pair.rack.addendum == 1.0


def _mutate(path_keys, value):
    data = _seed_data()
    node = data
    for k in path_keys[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path_keys[-1]]
    else:
        node[path_keys[-1]] = value
    return data


BAD = [
    (("pair", "module_mm"), KeyError, r"pair\.module_mm is missing"),
    (("pair", "module_mm"), -2.5, r"pair\.module_mm must be > 0"),
    (("pair", "module_mm"), "2.5", r"pair\.module_mm must be a number"),
    (("pair", "helix_angle_deg"), 31.0, r"pair\.helix_angle_deg allowed -30 to 30 degrees"),
    (("pair", "face_width_mm"), 0.0, r"pair\.face_width_mm must be > 0"),
    (("pair", "pressure_angle_deg"), 45.0, r"pair\.pressure_angle_deg must be <= 35"),
    (("pair", "width"), 3.0, r"pair\.width is not a known key"),
    (("pinion", "teeth"), 36.5, r"pinion\.teeth must be a whole number"),
    (("pinion", "teeth"), 2, r"pinion\.teeth must be between 5"),
    (("pinion", "material"), "unobtainium", r"pinion\.material = 'unobtainium' is not known"),
    (("gear", "material"), KeyError, r"gear\.material is missing"),
    (("load", "torque_Nm"), -1.0, r"load\.torque_Nm must be > 0"),
    (("load", "cycles"), 0, r"load\.cycles must be >= 1"),
    (("load", "cycles"), 1.5e6, r"load\.cycles must be a whole number"),
    (("materials", "POM", "wear_coefficient_mm3_per_Nm"), -1e-6,
     r"wear_coefficient_mm3_per_Nm must be > 0"),
    (("materials", "POM", "poisson_ratio"), 0.5, r"poisson_ratio must be <= 0.499"),
    (("materials", "POM", "density"), 1.4, r"materials\.POM\.density is not a known key"),
    (("load",), KeyError, r"\[load\] section is missing"),
    (("name",), KeyError, r"name is missing"),
    (("extra",), {}, r"extra is not a known key or section"),
    (("mesh",), {"contact_size_mm": 2.0}, r"mesh\.contact_size_mm .* must not exceed"),
    (("mesh",), {"order": 3}, r"mesh\.order must be between 1 and 2"),
    (("mesh",), {"element": "hex"}, r"mesh\.element must be one of quad, tri"),
    (("wear",), {"friction_coefficient": 1.5}, r"wear\.friction_coefficient must be "
     r"<= 1, got 1\.5"),
    (("wear",), {"friction_coefficient": -0.1}, r"wear\.friction_coefficient must be "
     r">= 0, got -0\.1"),
    (("wear",), {"smoothing": "gauss"}, r"wear\.smoothing must be one of"),
]


@pytest.mark.parametrize(("keys", "value", "message"), BAD,
                         ids=[".".join(k) + f"={v!r}"[:30] for k, v, _ in BAD])
def test_bad_input_names_the_key(keys, value, message):
    with pytest.raises(InputError, match=message):
        parse_case(_mutate(keys, value))


def test_polymer_pinion_without_wear_coefficient_is_refused():
    data = _seed_data()
    data["pinion"]["material"] = "PA66"
    with pytest.raises(InputError, match=r"materials\.PA66\.wear_coefficient_mm3_per_Nm"):
        parse_case(data)


def test_load_case_file_errors(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_case(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[pair\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_case(bad)


def test_loaded_case_records_its_source(seed_case, seed_case_path):
    assert seed_case.source == seed_case_path
    assert replace(seed_case, source=None).name == seed_case.name


def test_only_the_polymer_pair_wears_both_flanks():
    """The steel gears of the shipped cases have no wear coefficient: pinion-only, as
    before; the POM/PA66 pair's PA66 gear has one (a placeholder) and wears."""
    for path in sorted(CASES.glob("*.toml")):
        case = load_case(path)
        both = path.stem == "pom_pa66_17x34"
        assert (case.gear_material.wear_coefficient_mm3_per_Nm is not None) == both
        assert case.gear_wears is both, path.stem
        assert case.master_is_rigid() is not both


def _pa66_data(**gear_keys):
    """The POM/PA66 case with the PA66 gear's wear coefficient taken out (pinion-only)."""
    with (CASES / "pom_pa66_17x34.toml").open("rb") as fh:
        data = tomllib.load(fh)
    del data["materials"]["PA66"]
    data["gear"].update(gear_keys)
    return data


def test_gear_wears_when_its_material_has_a_wear_coefficient():
    data = _pa66_data()
    plain = parse_case(data)
    data["materials"]["PA66"] = {"wear_coefficient_mm3_per_Nm": 5e-6}
    worn = parse_case(data)
    assert worn.gear_wears is True
    assert worn.gear_material.wear_coefficient_mm3_per_Nmm == pytest.approx(5e-9)
    # the coefficient changes nothing else of the case
    assert replace(worn, gear_wears=False, gear_material=plain.gear_material) == plain


def test_gear_wears_key_forces_it_on_or_off():
    data = _pa66_data(wears=False)
    data["materials"]["PA66"] = {"wear_coefficient_mm3_per_Nm": 5e-6}
    assert parse_case(data).gear_wears is False  # off even with a coefficient
    data["gear"]["wears"] = True
    assert parse_case(data).gear_wears is True
    # wears = false on a gear without a coefficient is the default made explicit
    assert parse_case(_pa66_data(wears=False)) == parse_case(_pa66_data())


def test_wearing_gear_without_wear_coefficient_is_refused():
    with pytest.raises(InputError, match=r"materials\.PA66\.wear_coefficient_mm3_per_Nm "
                                         r"is needed: \[gear\] wears = true"):
        parse_case(_pa66_data(wears=True))
    with pytest.raises(InputError, match=r"gear\.wears must be true or false, got 'yes'"):
        parse_case(_pa66_data(wears="yes"))


def test_pinion_wears_key_is_refused():
    data = _seed_data()
    data["pinion"]["wears"] = True
    with pytest.raises(InputError, match=r"pinion\.wears is not a key of \[pinion\]: the "
                                         r"pinion always wears"):
        parse_case(data)
