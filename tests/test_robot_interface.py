"""The robot interface from the outside: robots a user writes, plugged in by path or by name,
and what reflexc says when one misbehaves (one line naming the robot, the call and the
sensor or action; no traceback; files written before left as they were)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from reflexc.errors import ReflexcError
from reflexc.robots import CHANGED, GOAL, TIME
from reflexc.robots.registry import check_robot, open_robot, registered
from reflexc.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
CORRIDOR = ROOT / "examples" / "corridor" / "corridor.rfx"

# A corridor robot that goes wrong in the way its class attribute BREAK says.
BROKEN = """
from reflexc.robots import Setting, StepRobot


class Broken(StepRobot):
    NAME = "broken"
    SENSORS = ("position", "door_open", "last")
    ACTIONS = ("forward", "back", "push")
    SETTINGS = {"step_budget": Setting(10, "movements per problem")}
    BREAK = "HOW"

    def new_problem(self, seed):
        return seed

    def start(self, problem):
        self.x = 1.0
        return self.readings()

    def step(self, action):
        if self.BREAK == "raises":
            raise RuntimeError("motor driver not found")
        if self.BREAK == "never_moves":
            return self.readings()
        self.x += 1.0
        return self.readings()

    def readings(self):
        out = {"position": self.x, "door_open": 0, "last": 0}
        if self.BREAK == "missing":
            del out["door_open"]
        if self.BREAK == "not_a_number":
            out["door_open"] = "closed"
        if self.BREAK == "outside":
            out["last"] = 7
        return out
"""


def _spec_with(tmp_path: Path, how: str) -> Path:
    (tmp_path / "broken.py").write_text(BROKEN.replace("HOW", how), encoding="utf-8")
    text = CORRIDOR.read_text(encoding="utf-8").replace('"robot.py:Corridor"', '"broken.py:Broken"')
    text = text.replace("step_budget = 60", "step_budget = 10")
    path = tmp_path / "broken.rfx"
    path.write_text(text, encoding="utf-8")
    return path


def _reflexc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "reflexc.cli", *args], capture_output=True, text=True, cwd=ROOT, timeout=300
    )


@pytest.mark.parametrize(
    ("how", "message"),
    [
        ("raises", "robot broken: step('forward') raised RuntimeError: motor driver not found"),
        ("missing", "robot broken: start() gave no reading for sensor 'door_open'"),
        ("not_a_number", "robot broken: start(): sensor 'door_open' read 'closed', not a finite number"),
        ("outside", "robot broken: start(): sensor 'last': reading 7 is not one of [0, 1, 2, 3]"),
    ],
)
def test_a_misbehaving_robot_is_one_line_and_no_file(tmp_path: Path, how: str, message: str) -> None:
    log = tmp_path / "log.jsonl"
    log.write_text("kept\n", encoding="utf-8")  # an earlier file of the same name stays as it was
    done = _reflexc("collect", str(_spec_with(tmp_path, how)), "--transitions", "20", "-o", str(log))
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert message in " ".join(done.stderr.split())
    assert log.read_text(encoding="utf-8") == "kept\n"
    assert not list(tmp_path.glob(".log.jsonl.*"))


def test_a_movement_that_never_changes_a_sensor_ends_on_the_time_limit(tmp_path: Path) -> None:
    robot = open_robot(load_spec(_spec_with(tmp_path, "never_moves")))
    robot.reset(robot.new_problem(1))
    movement = robot.execute("forward")
    assert movement.ended == TIME and movement.ticks == robot.MAX_TICKS


def test_the_corridor_moves_until_its_position_band_changes_and_reports_the_goal() -> None:
    robot = open_robot(load_spec(CORRIDOR))
    robot.reset({"start": 1.0, "door_open": True})
    first = robot.execute("forward")
    assert first.ended == CHANGED and first.after["position"] >= 6.5 > first.before["position"]
    endings = [robot.execute("forward").ended for _ in range(3)]
    assert endings[-1] == GOAL and robot.solved


def test_an_action_the_spec_lacks_is_refused_by_name() -> None:
    robot = open_robot(load_spec(CORRIDOR))
    robot.reset(robot.new_problem(3))
    with pytest.raises(
        ReflexcError, match="robot corridor: execute\\('jump'\\): the spec has no action 'jump'"
    ):
        robot.execute("jump")


def test_check_refuses_an_unknown_robot_setting_with_its_position(tmp_path: Path) -> None:
    spec = tmp_path / "c.rfx"
    text = CORRIDOR.read_text(encoding="utf-8").replace("step_budget = 60", "step_budgit = 60")
    spec.write_text(text, encoding="utf-8")
    (tmp_path / "robot.py").write_text((CORRIDOR.parent / "robot.py").read_text(encoding="utf-8"))
    with pytest.raises(ReflexcError) as caught:
        check_robot(load_spec(spec))
    assert "robot corridor has no setting 'step_budgit' (did you mean 'step_budget'?)" in caught.value.message
    assert (
        caught.value.position is not None
        and caught.value.position.line == text.splitlines().index("    step_budgit = 60") + 1
    )


def test_an_unknown_robot_name_suggests_a_registered_one() -> None:
    assert {"rover", "gripper", "thermostat", "courier"} <= set(registered())
    spec = load_spec(ROOT / "specs" / "rover.rfx")
    with pytest.raises(ReflexcError, match="no robot named 'rovr' \\(did you mean 'rover'\\?\\)"):
        check_robot(spec, "rovr")


def test_a_robot_lacking_a_sensor_of_the_spec_is_one_line() -> None:
    done = _reflexc("check", str(CORRIDOR), "--robot", "rover")
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert "robot rover gives no reading for sensor(s) position, door_open, last" in " ".join(
        done.stderr.split()
    )


def test_an_unknown_fault_names_the_robots_faults(tmp_path: Path) -> None:
    done = _reflexc(
        "learn", str(CORRIDOR), "--transitions", "10", "--fault", "revers", "-o", str(tmp_path / "x")
    )
    assert done.returncode == 1
    text = " ".join(done.stderr.split())
    assert "robot corridor has no fault 'revers' (did you mean 'reversed'?)" in text


def test_a_package_adds_a_robot_under_the_entry_point_group(monkeypatch: pytest.MonkeyPatch) -> None:
    from importlib.metadata import EntryPoint

    from reflexc.robots import registry

    point = EntryPoint("lake_cart", "reflexc.robots.rover:RoverSim", registry.ENTRY_POINTS)
    monkeypatch.setattr(
        registry, "entry_points", lambda group: [point] if group == registry.ENTRY_POINTS else []
    )
    assert registry.registered()["lake_cart"] == "reflexc.robots.rover:RoverSim"
    spec = load_spec(ROOT / "specs" / "rover.rfx")
    assert check_robot(spec, "lake_cart").NAME == "rover"


def test_a_step_robot_may_cap_a_movement_and_end_one_that_is_stuck(tmp_path: Path) -> None:
    # The thermostat's window routine is one step; the courier ends a drive that gets nowhere.
    from reflexc.robots.courier import Courier
    from reflexc.robots.thermostat import Thermostat

    thermostat = open_robot(load_spec(ROOT / "specs" / "thermostat.rfx"))
    assert thermostat.max_ticks("close_window") == 1 and thermostat.max_ticks("warm") == Thermostat.MAX_TICKS
    courier = open_robot(load_spec(ROOT / "specs" / "courier.rfx"))
    assert courier.max_ticks("PP") == 1 and courier.max_ticks("MF") == Courier.MAX_TICKS
    courier.reset(courier.new_problem(5))
    stalls = []
    for _ in range(60):  # drive until something stops the courier: an ended drive then ends at once
        m = courier.execute("MF")
        if m.ended == TIME:
            stalls.append(m.ticks)
            if len(stalls) == 2:
                break
    assert len(stalls) == 2 and stalls[1] == Courier.STALL_STEPS
