"""A human car's driver model from its scenario, and a person's session driven again."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml

from driver_station.human import HumanDriver, HumanParams, Seen
from driver_station.recorded import load_profile
from driver_station.sessionlog import SessionLog
from lab.runner import _driver
from mainframe.scenario import SCENARIO_DIR, load_scenario
from minicity.errors import InputError
from schemas import codec
from schemas.header import Header
from schemas.keys import MANUAL, Keys
from schemas.vehicle import ManualCommand


def _mixed(tmp_path: Path, **driver: object) -> Path:
    data = yaml.safe_load((SCENARIO_DIR / "mixed.yaml").read_text())
    data["vehicles"][2]["driver"] = driver  # car 4, the human
    path = tmp_path / "mixed.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _session(path: Path, speeds: list[tuple[float, bool]]) -> Path:
    """A session whose person asked for these (speed, dead-man held) at 50 Hz."""
    keys = Keys("minicity")
    with SessionLog(path, keys, {"car": "4", "station": "st4", "driver": "ada"}) as log:
        now = time.time_ns()
        for k, (v, held) in enumerate(speeds):
            t = now + k * 20_000_000
            cmd = ManualCommand(Header("station/st4", k, t), "4", "st4", v, 0.0, held)
            log.record(keys.key(MANUAL, car="4"), codec.encode(cmd), t)
    return path


def test_the_scenario_gives_the_human_its_model_and_the_station_gets_it(tmp_path):
    sc = load_scenario(str(_mixed(tmp_path, v0=0.35, reaction_s=1.1, speed_noise=0.0)))
    human = next(v for v in sc.spec.vehicles if v.id == "4")
    assert _driver(human) == ("--v0", "0.35", "--reaction-s", "1.1", "--speed-noise", "0.0")


@pytest.mark.parametrize(("driver", "field"), [
    ({"reaction_s": 0.0}, "vehicles[2].driver.reaction_s"),
    ({"gap_noise": 5.0}, "vehicles[2].driver.gap_noise"),
    ({"replay": "no-such.mcap"}, "vehicles[2].driver.replay"),
    ({"patience": 3}, "vehicles[2].driver"),
])
def test_a_bad_driver_model_is_refused_naming_its_field(tmp_path, driver, field):
    with pytest.raises(InputError) as exc:
        load_scenario(str(_mixed(tmp_path, **driver)))
    assert field in str(exc.value)


def test_a_driver_model_on_a_cav_is_refused(tmp_path):
    data = yaml.safe_load((SCENARIO_DIR / "mixed.yaml").read_text())
    data["vehicles"][0]["driver"] = {"v0": 0.3}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match=r"vehicles\[0\]\.driver"):
        load_scenario(str(path))


def test_a_replay_is_found_beside_the_scenario(tmp_path):
    _session(tmp_path / "ada.mcap", [(0.3, True)] * 10)
    sc = load_scenario(str(_mixed(tmp_path, replay="ada.mcap")))
    human = next(v for v in sc.spec.vehicles if v.id == "4")
    assert human.driver is not None and human.driver.replay == str(tmp_path / "ada.mcap")


def test_the_recorded_wish_is_replayed_from_when_the_person_first_drove(tmp_path):
    # 1 s braked waiting for the start, 2 s at 0.4, 1 s with the button released, 1 s at 0.2
    speeds = ([(0.0, False)] * 50 + [(0.4, True)] * 100 + [(0.4, False)] * 50
              + [(0.2, True)] * 50)
    profile = load_profile(_session(tmp_path / "s.mcap", speeds))
    assert profile.at(0.5) == 0.4 and profile.at(2.5) == 0.0 and profile.at(3.5) == 0.2
    assert profile.at(profile.duration + 0.5) == 0.4  # a longer run: again from the start


def test_a_session_without_driving_is_refused(tmp_path):
    with pytest.raises(InputError, match="no driving"):
        load_profile(_session(tmp_path / "s.mcap", [(0.0, False)] * 20))
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap")
    with pytest.raises(InputError, match="not a readable driving session"):
        load_profile(bad)


def test_the_scripted_driver_holds_to_the_desired_speed_it_is_given():
    sc = load_scenario("mixed")
    path = sc.road.paths["P3"]
    driver = HumanDriver(path, HumanParams(reaction_s=0.5, speed_noise=0.0), seed=1)
    pose = path.pose(1.0)
    v = 0.0
    for k in range(400):  # 8 s at 50 Hz, the car doing what it is told
        d = driver.step(k * 0.02, Seen("4", pose.x, pose.y, pose.heading, v), [], desired=0.2)
        v = d.speed
    assert v == pytest.approx(0.2, abs=0.01)
    for k in range(400, 700):
        d = driver.step(k * 0.02, Seen("4", pose.x, pose.y, pose.heading, v), [], desired=0.0)
        v = d.speed
    assert v == 0.0
