"""Preset loading: strict validation of the model section and the hash that names a region."""

from __future__ import annotations

import copy
import math

import pytest
import yaml

from vehstab_core.errors import ConfigError, PresetNameWarning
from vehstab_core.model.params import load_preset, model_hash, parse_model_section


def _doc(config_dir):
    return yaml.safe_load((config_dir / "vehicle.yaml").read_text())


def _write(tmp_path, doc, name="p.yaml", key=None):
    """Write ``doc`` as ``name``; its ``preset:`` key is the file's stem unless ``key`` is given."""
    path = tmp_path / name
    doc = copy.deepcopy(doc)
    doc["/**"]["ros__parameters"]["preset"] = path.stem if key is None else key
    path.write_text(yaml.safe_dump(doc))
    return path


def test_presets_load_with_expected_values(config_dir):
    default = load_preset(config_dir / "vehicle.yaml")
    printed = load_preset(config_dir / "paper_as_printed.yaml")
    assert default.name == "vehicle" and printed.name == "paper_as_printed"
    bmw = load_preset(config_dir / "bmw_320i.yaml")
    assert bmw.name == "bmw_320i" and bmw.model.vehicle.mass == 1093.3
    assert bmw.model.tyre_front.b == bmw.model.tyre_rear.b  # the same tyre on both axles
    assert len({default.hash, printed.hash, bmw.hash}) == 3
    assert default.model.vehicle.rear_axle_distance == 1.56
    assert printed.model.vehicle.rear_axle_distance == 1.9
    for p in (default, printed):
        assert p.model.vehicle.mass == 1650.0
        assert p.model.road.mu == 0.3 and p.model.road.mu_ref == 0.3
        assert p.model.tyre_front.d == -2574.7 and p.model.tyre_rear.b == 18.631
    assert default.hash != printed.hash


@pytest.mark.parametrize(
    "path, value, match",
    [
        (("vehicle", "mass"), 0.0, r"model\.vehicle\.mass: must be > 0"),
        (("vehicle", "mass"), -5.0, r"model\.vehicle\.mass"),
        (("vehicle", "yaw_inertia"), float("nan"), r"model\.vehicle\.yaw_inertia: must be finite"),
        (("vehicle", "front_axle_distance"), float("inf"), r"front_axle_distance"),
        (("vehicle", "rear_axle_distance"), "1.5", r"rear_axle_distance: expected a number"),
        (("vehicle", "mass"), True, r"mass: expected a number"),
        (("tyre_front", "e"), 1.5, r"tyre_front\.e: must be < 1"),
        (("tyre_rear", "c"), 2.5, r"tyre_rear\.c"),
        (("tyre_rear", "d"), 0.0, r"tyre_rear\.d: must be non-zero"),
        (("road", "mu"), 0.0, r"road\.mu: must be in"),
        (("road", "mu_ref"), -0.3, r"road\.mu_ref"),
    ],
)
def test_bad_values_name_the_key(tmp_path, config_dir, path, value, match):
    doc = _doc(config_dir)
    doc["/**"]["ros__parameters"]["model"][path[0]][path[1]] = value
    with pytest.raises(ConfigError, match=match):
        load_preset(_write(tmp_path, doc))


def test_unknown_and_missing_keys_are_refused(tmp_path, config_dir):
    doc = _doc(config_dir)
    bad = copy.deepcopy(doc)
    bad["/**"]["ros__parameters"]["model"]["vehicle"]["wheel_radius"] = 0.3
    with pytest.raises(ConfigError, match=r"model\.vehicle: unknown key\(s\) wheel_radius"):
        load_preset(_write(tmp_path, bad))
    bad = copy.deepcopy(doc)
    bad["/**"]["ros__parameters"]["model"]["aero"] = {}
    with pytest.raises(ConfigError, match=r"model: unknown key\(s\) aero"):
        load_preset(_write(tmp_path, bad))
    bad = copy.deepcopy(doc)
    del bad["/**"]["ros__parameters"]["model"]["tyre_rear"]["b"]
    with pytest.raises(ConfigError, match=r"model\.tyre_rear\.b: missing"):
        load_preset(_write(tmp_path, bad))
    bad = copy.deepcopy(doc)
    del bad["/**"]["ros__parameters"]["model"]
    with pytest.raises(ConfigError, match="no `model` section"):
        load_preset(_write(tmp_path, bad))


@pytest.mark.parametrize("text", ["", "just a string", "- a\n- list", "a: [unclosed", "/**: 3"])
def test_malformed_files_are_refused(tmp_path, text):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError):
        load_preset(path)


def test_node_entries_are_the_nodes_settings(tmp_path, config_dir):
    """Each node's own settings in /**/<node> (or a named node entry), apart from /**."""
    preset = load_preset(config_dir / "vehicle.yaml")
    assert {"simulator", "monitor", "estimator", "bringup"} <= set(preset.nodes)
    assert preset.nodes["monitor"]["grip_margin_fraction"] == 0.1
    assert "rate" in preset.nodes["simulator"] and "model" not in preset.nodes
    doc = _doc(config_dir)
    doc["/car1/monitor"] = {"ros__parameters": {"hold_time": 0.05}}
    loaded = load_preset(_write(tmp_path, doc))
    assert loaded.nodes["monitor"]["hold_time"] == 0.05  # merged after /**/monitor
    assert loaded.nodes["monitor"]["grip_margin_fraction"] == 0.1


def test_the_old_layout_of_node_settings_is_refused(tmp_path, config_dir):
    """Node sections inside /** (the layout before node entries) name the new one."""
    doc = _doc(config_dir)
    doc["/**"]["ros__parameters"]["monitor"] = doc.pop("/**/monitor")["ros__parameters"]
    with pytest.raises(ConfigError, match=r"`monitor:` under the shared entry.*`/\*\*/monitor:`"):
        load_preset(_write(tmp_path, doc))


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_preset(tmp_path / "nope.yaml")


def test_hash_ignores_node_sections_but_not_model_values(tmp_path, config_dir):
    doc = _doc(config_dir)
    base = load_preset(_write(tmp_path, doc, "a.yaml"))
    doc2 = copy.deepcopy(doc)
    doc2["/**/monitor"] = {"ros__parameters": {"rate": 50}}
    assert load_preset(_write(tmp_path, doc2, "b.yaml")).hash == base.hash
    doc3 = copy.deepcopy(doc)
    doc3["/**"]["ros__parameters"]["model"]["vehicle"]["mass"] = 1650.0000001
    assert load_preset(_write(tmp_path, doc3, "c.yaml")).hash != base.hash
    assert model_hash(base.model) == base.hash and len(base.hash) == 64


def test_integers_are_accepted_as_numbers(config_dir):
    doc = _doc(config_dir)["/**"]["ros__parameters"]["model"]
    doc["vehicle"]["mass"] = 1650
    params = parse_model_section(doc)
    assert isinstance(params.vehicle.mass, float) and math.isclose(params.vehicle.mass, 1650)


def test_the_preset_key_names_the_preset(tmp_path, config_dir):
    doc = _doc(config_dir)
    assert load_preset(_write(tmp_path, doc, "my_car.yaml")).name == "my_car"
    # The key wins over the file name, with a warning that says both.
    with pytest.warns(PresetNameWarning, match=r"'other_car'.*my_copy\.yaml"):
        assert load_preset(_write(tmp_path, doc, "my_copy.yaml", key="other_car")).name \
            == "other_car"
    # No key: the file name.
    bare = copy.deepcopy(doc)
    del bare["/**"]["ros__parameters"]["preset"]
    path = tmp_path / "bare_car.yaml"
    path.write_text(yaml.safe_dump(bare))
    assert load_preset(path).name == "bare_car"
    for bad in ("", "../x", 3, "a b"):
        with pytest.raises(ConfigError, match="preset: expected a name"):
            load_preset(_write(tmp_path, doc, "bad.yaml", key=bad))


def test_cli_says_the_name_mismatch_in_one_line(tmp_path, config_dir, capsys):
    from vehstab_core.cli.app import main

    path = _write(tmp_path, _doc(config_dir), "copy.yaml", key="vehicle")
    assert main(["equilibria", "--config", str(path), "--steering-angle", "0",
                 "--speed", "20"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vehstab equilibria: warning: ")


def test_region_range_is_optional_and_in_the_hash_only_when_changed(tmp_path, config_dir):
    from vehstab_core.model.params import RegionRange

    doc = _doc(config_dir)
    explicit = load_preset(_write(tmp_path, doc, "explicit.yaml"))
    assert explicit.model.region == RegionRange()
    bare = copy.deepcopy(doc)
    del bare["/**"]["ros__parameters"]["model"]["region"]
    none = load_preset(_write(tmp_path, bare, "none.yaml"))
    # The defaults written out or left out: the same model, the same hash as before the keys.
    assert none.model == explicit.model and none.hash == explicit.hash
    assert "region" not in explicit.model.to_dict()
    partial = copy.deepcopy(bare)
    partial["/**"]["ros__parameters"]["model"]["region"] = {"steering_angle_max": 0.5}
    wide = load_preset(_write(tmp_path, partial, "wide.yaml"))
    assert wide.model.region.steering_angle_max == 0.5 and wide.model.region.rows == 181
    assert wide.hash != none.hash
    assert parse_model_section(wide.model.to_dict()) == wide.model  # as stored in a region file


@pytest.mark.parametrize("region, match", [
    ({"rows": 12.5}, r"model\.region\.rows: expected an integer"),
    ({"rows": 2}, r"model\.region\.rows: must be >= 3"),
    ({"steering_angle_max": 2.0}, r"steering_angle_max: must be in"),
    ({"speed_min": 50.0, "speed_max": 40.0}, r"speed_max .* must exceed speed_min"),
    ({"basin_steering_step": 0.5}, r"basin_steering_step: must not exceed"),
    ({"speed_max": float("nan")}, r"speed_max: must be finite"),
    ({"width": 3}, r"model\.region: unknown key\(s\) width"),
])
def test_bad_region_ranges_are_refused(tmp_path, config_dir, region, match):
    doc = _doc(config_dir)
    doc["/**"]["ros__parameters"]["model"]["region"] = region
    with pytest.raises(ConfigError, match=match):
        load_preset(_write(tmp_path, doc))
